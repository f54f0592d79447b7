# make time-optimal: the time-optimal reference of benchmark scenarios (training/time_optimal.py,
# docs/time_optimal.md): trajectory optimisation of the torque sequence (CasADi + IPOPT on the URDF's
# free-floating model), every time verified by replaying the torques in the simulator (its verdict).
#   make time-optimal [EVERY=10] [LIMIT=N] [OUT=docs/data/time_optimal.csv] [FIG=docs/img/time_optimal.png] [ARGS=...]
# The values reach the command through the environment, never re-parsed by the shell.
.PHONY: time-optimal
time-optimal: export FFM_TO_EVERY := $(or $(EVERY),10)
time-optimal: export FFM_TO_LIMIT := $(or $(LIMIT),0)
time-optimal: export FFM_TO_OUT := $(or $(OUT),docs/data/time_optimal.csv)
time-optimal: export FFM_TO_FIG := $(or $(FIG),docs/img/time_optimal.png)
time-optimal: $(TRAIN_LIBS) | $(DEPS_STAMP)
	@$(TRAIN_ENV) $(PY) -m ffm.training.time_optimal --every "$$FFM_TO_EVERY" --limit "$$FFM_TO_LIMIT" \
	  --out "$$FFM_TO_OUT" --figure "$$FFM_TO_FIG" $(ARGS)
