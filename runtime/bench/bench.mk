# make bench-runtime: see python/ffm/bench_runtime.py. Uses the generated seeded policy so that the C,
# PyTorch and ONNX Runtime figures are for the very same actor.
$(BIN)/bench_runtime: runtime/bench/bench_forward.c $(RT_CORE_OBJ) $(RT_DIR)/ffm_policy_compiled.c $(GEN)/init_policy.h
	@mkdir -p $(dir $@)
	$(CC) $(CFLAGS) -std=c99 $(WARN) -D_POSIX_C_SOURCE=200809L -I$(RT_DIR) \
	  -DFFM_POLICY_HEADER='"$(abspath $(GEN)/init_policy.h)"' $< $(RT_DIR)/ffm_policy_compiled.c $(RT_CORE_OBJ) -o $@ -lm

# The int8 rows: the shipped policy's fp32 and int8 builds in one binary (the int8 binding renamed), timed
# alternately in one run, and int8's action deviation over the states of flights of the shipped policy.
$(RT_OBJ)/bench/policy_int8_renamed.o: $(RT_DIR)/ffm_policy_compiled.c $(RT_POLICY_INT8) $(RT_HDRS)
	@mkdir -p $(dir $@)
	$(CC) $(RT_CFLAGS) -DFFM_POLICY_HEADER='"$(abspath $(RT_POLICY_INT8))"' -Dffm_policy_compiled=ffm_policy_compiled_int8 -c $< -o $@

$(BIN)/bench_int8: runtime/bench/bench_int8.c $(RT_CORE_OBJ) $(RT_OBJ)/policy_default.o $(RT_OBJ)/bench/policy_int8_renamed.o
	@mkdir -p $(dir $@)
	$(CC) $(CFLAGS) -std=c99 $(WARN) -D_POSIX_C_SOURCE=200809L -I$(RT_DIR) $^ -o $@ -lm

bench-runtime: $(BIN)/bench_runtime $(GEN)/init_checkpoint.pt $(BIN)/bench_int8 $(GEN)/flight_states.f64
	$(RT_PYENV) $(PY) -m ffm.bench_runtime --bench-bin $(BIN)/bench_runtime --ckpt $(GEN)/init_checkpoint.pt \
	  --obj-dir $(RT_OBJ) --int8-bin $(BIN)/bench_int8 --int8-states $(GEN)/flight_states.f64

# The states of 25 flights of the shipped policy (no noise, then 24 noisy seeds; 10,025 states, the bench uses
# the first 10,000): the int8 deviation set.
$(GEN)/flight_states.f64: $(RTT_DIR)/record_flight_states.py $(RT_SHIPPED_CKPT) $(SIM_LIB) $(RT_PYLIB) | $(DEPS_STAMP)
	@mkdir -p $(dir $@)
	$(SAN_PY_ENV) $(RT_PYENV) FFSIM_LIB=$(CURDIR)/$(SIM_LIB) $(PY) $(RTT_DIR)/record_flight_states.py --ckpt $(RT_SHIPPED_CKPT) \
	  --noisy-seeds 24 --out $@

# make bench-l1-int8: the measured trade-off of layer 1 int8 weight-only (runtime/README.md, "int8"), not a shipped
# build: the shipped layer 1 in fp32 against an int8 kernel with fp32 activations, alternating, and its deviation.
.PHONY: bench-l1-int8
$(BIN)/bench_l1_int8: runtime/bench/bench_l1_int8.c $(RT_CORE_OBJ) $(RT_OBJ)/policy_default.o
	@mkdir -p $(dir $@)
	$(CC) $(CFLAGS) -std=c99 $(RT_FPFLAGS) $(WARN) -D_POSIX_C_SOURCE=200809L -I$(RT_DIR) $^ -o $@ -lm

bench-l1-int8: $(BIN)/bench_l1_int8 $(GEN)/flight_states.f64
	$< $(GEN)/flight_states.f64 10000
