# training/: the Gymnasium environment, the paper's reward, DDPG/TD3, evaluation (docs/training.md).
#   make train CASE=1|2|3 [OUT=runs/case1-seed0] [ARGS="--seed 1 --set run.total_steps=100000"] [RESUME=1]
#   make evaluate CKPT=runs/case1-seed0/best.pt [CASE=1] [NOISE=on|off] [SEEDS=5] [ARGS=...]
#   make sweep [GRID=training/sweeps/cases_seeds.toml] [OUT=runs/sweep-<date>] [ARGS="--num-cpus 2"]  (RAY_ADDRESS: a cluster)
#   make test-training, make bench-train
TRAIN_LIBS := $(LIB)/libffsim.so $(LIB)/libffm_obs.so
TRAIN_ENV  := FFSIM_LIB=$(CURDIR)/$(LIB)/libffsim.so FFM_OBS_LIB=$(CURDIR)/$(LIB)/libffm_obs.so
CASE ?= 1
OUT  ?= runs/case$(CASE)-seed0

GRID ?= training/sweeps/cases_seeds.toml

.PHONY: train evaluate sweep test-training bench-train
TESTS   += test-training
BENCHES += bench-train

train: $(TRAIN_LIBS) | $(DEPS_STAMP)
	@[ -f training/configs/case$(CASE).toml ] || { echo "make train: CASE=$(CASE): no training/configs/case$(CASE).toml (use CASE=1, 2 or 3)"; exit 2; }
	$(TRAIN_ENV) $(PY) -m ffm.training.train --config training/configs/case$(CASE).toml --out $(OUT) $(if $(RESUME),--resume) $(ARGS)

evaluate: $(TRAIN_LIBS) | $(DEPS_STAMP)
	@[ -n "$(CKPT)" ] || { echo "usage: make evaluate CKPT=runs/case1-seed0/best.pt [CASE=1] [NOISE=on|off] [SEEDS=5] [ARGS=...]"; exit 2; }
	$(TRAIN_ENV) $(PY) -m ffm.training.evaluate $(CKPT) $(if $(filter command line,$(origin CASE)),--config training/configs/case$(CASE).toml) $(if $(NOISE),--noise $(NOISE)) $(if $(SEEDS),--seeds $(SEEDS)) $(ARGS)

# OUT defaults to the train target's folder above: the sweep takes its own unless OUT is given.
sweep: $(TRAIN_LIBS) $(BIN)/ffm-flight $(BIN)/ffsim-node | $(DEPS_STAMP)
	@[ -f "$(GRID)" ] || { echo "make sweep: GRID=$(GRID): no such file (see training/sweeps/)"; exit 2; }
	$(TRAIN_ENV) $(PY) -m ffm.training.sweep $(GRID) --out $(if $(filter file,$(origin OUT)),runs/sweep-$(shell date +%Y%m%d-%H%M%S),$(OUT)) $(ARGS)

test-training: $(TRAIN_LIBS) $(BIN)/ffsim-node $(BIN)/ffm-flight | $(DEPS_STAMP)   # the flight tests fly the C loop
	$(TRAIN_ENV) $(PY) -m pytest -q $(PYTEST_PAR) tests/training

bench-train: $(TRAIN_LIBS) | $(DEPS_STAMP)
	$(TRAIN_ENV) $(PY) -m ffm.training.bench
