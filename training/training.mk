# training/: the Gymnasium environment, the paper's reward, DDPG/TD3, evaluation (docs/training.md).
#   make train CASE=1|2|3 [OUT=runs/case1-seed0] [ARGS="--seed 1 --set run.total_steps=100000"] [RESUME=1]
#   make evaluate CKPT=runs/case1-seed0/best.pt [CASE=1] [NOISE=on|off] [SEEDS=5] [ARGS=...]
#   make sweep [GRID=training/sweeps/cases_seeds.toml] [OUT=runs/sweep-<date>] [ARGS="--num-cpus 2"]  (RAY_ADDRESS: a cluster)
#   make test-training, make bench-train
# libffm_update.so: agent.update = "native", the DDPG update over oneDNN (training/native/ffm_update.h).
# -march=native: it is built on the machine that trains (build/ is never shipped), for the AMX/AVX-512 loops;
# -fno-math-errno: sqrt without its errno branch, so Adam's loop vectorizes (the results are the same IEEE sqrt).
UPDATE_LIB := $(LIB)/libffm_update.so
TRAIN_LIBS := $(LIB)/libffsim.so $(LIB)/libffm_obs.so $(UPDATE_LIB)
TRAIN_ENV  := FFSIM_LIB=$(CURDIR)/$(LIB)/libffsim.so FFM_OBS_LIB=$(CURDIR)/$(LIB)/libffm_obs.so \
              FFM_UPDATE_LIB=$(CURDIR)/$(UPDATE_LIB)
ALL += $(UPDATE_LIB)

$(UPDATE_LIB): training/native/ffm_update.cpp training/native/ffm_update.h | $(DEPS_STAMP)
	@mkdir -p $(dir $@)
	$(CXX) -std=c++17 $(CXXFLAGS) -O3 -march=native -fno-math-errno $(WARN) -fPIC -shared $(LDFLAGS) $< -ldnnl -lgomp -o $@
CASE ?= 1
OUT  ?= runs/case$(CASE)-seed0

GRID ?= training/sweeps/cases_seeds.toml

.PHONY: train evaluate sweep test-training bench-train test-native-san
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

# The native update's tests against its library built with ASan + UBSan (make test-san runs it with SAN=1: every
# library here is then the sanitized build under build-san/).
test-native-san: $(TRAIN_LIBS) | $(DEPS_STAMP)
	$(SAN_PY_ENV) $(TRAIN_ENV) $(PY) -m pytest -q -p no:cacheprovider tests/training/test_native_update.py

bench-train: $(TRAIN_LIBS) | $(DEPS_STAMP)
	$(TRAIN_ENV) $(PY) -m ffm.training.bench
