# make eval-set: fly every scenario of a held-out set through the C flight loop (training/eval_set.py).
#   make eval-set [SET=benchmark|validation] [CONTROLLER=mlp|pd-ik|resolved-rate|hold-avoid|plan|mlp-hold|mlp-rate] [POLICY=file.h|file.pt]
#                 (CONTROLLER by default: the policy's own, mlp for a torque policy, mlp-rate for a joint-rate one)
#                 [PLANS=dir] (CONTROLLER=plan: dir/<scenario>.plan, time_optimal --plans; hold-avoid where none)
#                 [NOISE=0|1] [JOBS=2] [LIMIT=N] [OUT=dir] [ARGS=...]  (ARGS="--obstacle-radius scenario": hold-avoid;
#                 ARGS="--reference none": without the time-optimal column, default docs/data/time_optimal.csv)
# Lockstep, JOBS flights at a time (default 2: both cores), each through ffm.flight.launcher; one CSV row per
# episode in OUT/episodes.csv; the last line: eval-set: <N> scenarios, strict success <S>%, capture <C>%, ...
# The values reach the command through the environment, never re-parsed by the shell.
.PHONY: eval-set
eval-set: export FFM_EVAL_SET := $(or $(SET),benchmark)
eval-set: export FFM_EVAL_CONTROLLER := $(CONTROLLER)
eval-set: export FFM_EVAL_POLICY := $(POLICY)
eval-set: export FFM_EVAL_NOISE := $(or $(NOISE),0)
eval-set: export FFM_EVAL_JOBS := $(or $(JOBS),2)
eval-set: export FFM_EVAL_LIMIT := $(or $(LIMIT),0)
eval-set: export FFM_EVAL_OUT := $(OUT)
eval-set: export FFM_EVAL_PLANS := $(PLANS)
eval-set: $(TRAIN_LIBS) $(BIN)/ffsim-node $(BIN)/ffm-flight | $(DEPS_STAMP)
	@$(TRAIN_ENV) $(PY) -m ffm.training.eval_set --set "$$FFM_EVAL_SET" --controller "$$FFM_EVAL_CONTROLLER" \
	  --policy "$$FFM_EVAL_POLICY" --noise "$$FFM_EVAL_NOISE" --jobs "$$FFM_EVAL_JOBS" --limit "$$FFM_EVAL_LIMIT" \
	  $${FFM_EVAL_OUT:+--out "$$FFM_EVAL_OUT"} $${FFM_EVAL_PLANS:+--plans "$$FFM_EVAL_PLANS"} --bin "$(CURDIR)/$(BIN)" $(ARGS)
