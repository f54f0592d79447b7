# runtime/: the C99 policy core, libffm_obs.so (the observation builder's C ABI for Python), ffm-act,
# the cmocka tests (tests/runtime), the cross build (make cross) and the bench (make bench-runtime).
# Included by the top-level Makefile, which defines BUILD BIN LIB OBJ GEN PY CC CFLAGS WARN DEPS_STAMP.

RT_DIR    := runtime/core
RT_OBJ    := $(OBJ)/runtime
# The core's own rule: strict C99, no extensions, warnings are errors; also what `make cross` uses.
# -ffp-contract=off: no multiply-add is fused into an FMA (GCC ignores the core's STDC FP_CONTRACT pragma):
# the integrator keeps it, with -std=c99 and without -ffast-math, for bit-identical torques on every build.
RT_FPFLAGS := -ffp-contract=off
RT_STD    := -std=c99 -pedantic $(RT_FPFLAGS) $(WARN)
RT_CFLAGS := $(CFLAGS) $(RT_STD) -I$(RT_DIR)
RT_CORE   := ffm_obs ffm_mlp ffm_mlp_q8 ffm_crc32 ffm_policy
RT_CORE_SRC := $(addprefix $(RT_DIR)/,$(addsuffix .c,$(RT_CORE)))
RT_CORE_OBJ := $(addprefix $(RT_OBJ)/,$(addsuffix .o,$(RT_CORE)))
RT_HDRS   := $(wildcard $(RT_DIR)/*.h)

# Python loads this one: always without sanitizers (an ASan .so cannot be dlopen'ed into python: its rule
# uses $(OPT), never CFLAGS), in this build's $(LIB), where training.mk's TRAIN_LIBS also expects it
# (`make BUILD=build-x eval-set` had no rule for build-x/lib/libffm_obs.so). The make rules pass it by
# path (FFM_OBS_LIB, --obs-lib); python/ffm/obs.py's default, build/lib, is `make`'s own.
RT_PYLIB  := $(LIB)/libffm_obs.so
# The compiled-in policy: exported at build time from the shipped checkpoint (the checkpoint is the source;
# the 2.5 MB header is generated, never committed). `make` leaves it at $(RT_POLICY) for embedded users.
# Exported every time by the same deterministic exporter, it is byte-identical from build to build.
RT_SHIPPED_CKPT := runtime/policy/default_policy.pt
RT_POLICY := $(GEN)/default_policy.h
# Tests and tools that need "the header compiled into ffm-flight" read it from here.
export FFM_POLICY_HEADER := $(abspath $(RT_POLICY))
export FFM_POLICY_HEADER_INT8 := $(abspath $(GEN)/default_policy_int8.h)
RT_EXPORT := export/ffm_export.py export/ffm_checkpoint.py export/ffm_quant.py python/ffm/obs.py python/ffm/fileio.py
# The int8 build of the same checkpoint (runtime/README.md, "int8"): `make run POLICY=$(RT_POLICY_INT8)` flies it.
RT_POLICY_INT8 := $(GEN)/default_policy_int8.h
RT_PYENV  := FFM_OBS_LIB=$(RT_PYLIB)

ALL     += $(RT_PYLIB) $(BIN)/ffm-act $(RT_POLICY) $(RT_POLICY_INT8)
TESTS   += test-runtime
BENCHES += bench-runtime

.PHONY: runtime test-runtime test-runtime-c test-runtime-py test-runtime-arm cross bench-runtime
runtime: $(RT_PYLIB) $(BIN)/ffm-act

$(RT_OBJ)/%.o: $(RT_DIR)/%.c $(RT_HDRS)
	@mkdir -p $(dir $@)
	$(CC) $(RT_CFLAGS) -fstack-usage -c $< -o $@

$(RT_PYLIB): $(RT_DIR)/ffm_obs.c $(RT_HDRS)
	@mkdir -p $(dir $@)
	$(CC) $(OPT) -g $(RT_STD) -fPIC -shared $< -o $@ -lm

# ---- policies -------------------------------------------------------------------------------------------
$(GEN)/init_checkpoint.pt: export/make_init_checkpoint.py export/ffm_checkpoint.py $(RT_PYLIB) | $(DEPS_STAMP)
	@mkdir -p $(dir $@)
	$(RT_PYENV) $(PY) -m ffm.export.make_init_checkpoint --seed 0 --out $@

$(GEN)/init_policy.h: $(GEN)/init_checkpoint.pt $(RT_EXPORT) $(RT_PYLIB)
	$(PY) -m ffm.export.ffm_export $< -o $@ --obs-lib $(RT_PYLIB)

$(RT_POLICY): $(RT_SHIPPED_CKPT) $(RT_EXPORT) $(RT_PYLIB) | $(DEPS_STAMP)
	@mkdir -p $(dir $@)
	$(PY) -m ffm.export.ffm_export $< -o $@ --obs-lib $(RT_PYLIB)

$(RT_POLICY_INT8): $(RT_SHIPPED_CKPT) $(RT_EXPORT) $(RT_PYLIB) | $(DEPS_STAMP)
	@mkdir -p $(dir $@)
	$(PY) -m ffm.export.ffm_export $< -o $@ --int8 --obs-lib $(RT_PYLIB)

$(GEN)/init_policy_int8.h: $(GEN)/init_checkpoint.pt $(RT_EXPORT) $(RT_PYLIB)
	$(PY) -m ffm.export.ffm_export $< -o $@ --int8 --obs-lib $(RT_PYLIB)

$(RT_OBJ)/policy_int8.o: $(RT_DIR)/ffm_policy_compiled.c $(RT_POLICY_INT8) $(RT_HDRS)
	@mkdir -p $(dir $@)
	$(CC) $(RT_CFLAGS) -fstack-usage -DFFM_POLICY_HEADER='"$(abspath $(RT_POLICY_INT8))"' -c $< -o $@

# Policy binding objects: one per header; the #error checks of ffm_policy_compiled.c run here.
$(RT_OBJ)/policy_default.o: $(RT_DIR)/ffm_policy_compiled.c $(RT_POLICY) $(RT_HDRS)
	@mkdir -p $(dir $@)
	$(CC) $(RT_CFLAGS) -fstack-usage -DFFM_POLICY_HEADER='"$(abspath $(RT_POLICY))"' -c $< -o $@

$(RT_OBJ)/policy_parity.o: $(RT_DIR)/ffm_policy_compiled.c $(GEN)/parity_policy.h $(RT_HDRS)
	@mkdir -p $(dir $@)
	$(CC) $(RT_CFLAGS) -DFFM_POLICY_HEADER='"$(abspath $(GEN)/parity_policy.h)"' -c $< -o $@

# ---- ffm-act --------------------------------------------------------------------------------------------
$(RT_OBJ)/tools/%.o: runtime/tools/%.c runtime/tools/policy_file.h $(RT_HDRS)
	@mkdir -p $(dir $@)
	$(CC) $(CFLAGS) -std=c99 $(WARN) -D_POSIX_C_SOURCE=200809L -c $< -o $@

$(BIN)/ffm-act: $(RT_OBJ)/tools/ffm_act.o $(RT_OBJ)/tools/policy_file.o $(RT_OBJ)/policy_default.o $(RT_CORE_OBJ)
	@mkdir -p $(dir $@)
	$(CC) $(CFLAGS) $(LDFLAGS) $^ -o $@ -lm

include tests/runtime/tests.mk
include runtime/bench/bench.mk
