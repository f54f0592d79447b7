# make time-optimal: the time-optimal reference of benchmark scenarios (training/time_optimal.py,
# docs/time_optimal.md): trajectory optimisation of the torque sequence (CasADi + IPOPT on the URDF's
# free-floating model), every time verified by replaying the torques in the simulator (its verdict).
#   make time-optimal [EVERY=10] [LIMIT=N] [OUT=docs/data/time_optimal.csv] [FIG=docs/img/time_optimal.png] [ARGS=...]
# The values reach the command through the environment, never re-parsed by the shell.
.PHONY: time-optimal
# Only a value given on the command line or in the environment counts: training.mk has a default OUT of its
# own (runs/case1-seed0), which the first run of this target took for its CSV path.
to_given = $(if $(filter command line environment,$(origin $(1))),$($(1)),$(2))
time-optimal: export FFM_TO_EVERY := $(call to_given,EVERY,10)
time-optimal: export FFM_TO_LIMIT := $(call to_given,LIMIT,0)
time-optimal: export FFM_TO_OUT := $(call to_given,OUT,docs/data/time_optimal.csv)
time-optimal: export FFM_TO_FIG := $(call to_given,FIG,docs/img/time_optimal.png)
time-optimal: $(TRAIN_LIBS) | $(DEPS_STAMP)
	@$(TRAIN_ENV) $(PY) -m ffm.training.time_optimal --every "$$FFM_TO_EVERY" --limit "$$FFM_TO_LIMIT" \
	  --out "$$FFM_TO_OUT" --figure "$$FFM_TO_FIG" $(ARGS)

# make plan SCENARIO=file [PLANS=dir]: the time-optimal plan of one scenario (a mission's target), written to
# dir/<name>.plan (default runs/plans) with its row in dir/<name>.csv; fly it through the C loop with
#   make run CONTROLLER=plan PLAN=dir/<name>.plan SCENARIO=file [MODE=lockstep] [NOISE=1]
# The first run on a machine compiles the model (20-30 min of gcc, kept by training/jit_cache.py); then about a
# CPU minute per scenario.
.PHONY: plan
plan: export FFM_PLAN_SCENARIO := $(SCENARIO)
plan: export FFM_PLAN_DIR := $(call to_given,PLANS,runs/plans)
plan: $(TRAIN_LIBS) | $(DEPS_STAMP)
	@if [ -z "$$FFM_PLAN_SCENARIO" ]; then echo "make plan: SCENARIO=file is required" >&2; exit 2; fi
	@$(TRAIN_ENV) $(PY) -m ffm.training.time_optimal --scenarios "$$FFM_PLAN_SCENARIO" --plans "$$FFM_PLAN_DIR" \
	  --out "$$FFM_PLAN_DIR/$$(basename -- "$$FFM_PLAN_SCENARIO" .scenario).csv" $(ARGS)
