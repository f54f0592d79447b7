# make bench-runtime: see python/ffm/bench_runtime.py. Uses the generated seeded policy so that the C,
# PyTorch and ONNX Runtime figures are for the very same actor.
$(BIN)/bench_runtime: runtime/bench/bench_forward.c $(RT_CORE_OBJ) $(RT_DIR)/ffm_policy_compiled.c $(GEN)/init_policy.h
	@mkdir -p $(dir $@)
	$(CC) $(CFLAGS) -std=c99 $(WARN) -D_POSIX_C_SOURCE=200809L -I$(RT_DIR) \
	  -DFFM_POLICY_HEADER='"$(abspath $(GEN)/init_policy.h)"' $< $(RT_DIR)/ffm_policy_compiled.c $(RT_CORE_OBJ) -o $@ -lm

bench-runtime: $(BIN)/bench_runtime $(GEN)/init_checkpoint.pt
	$(RT_PYENV) $(PY) -m ffm.bench_runtime --bench-bin $(BIN)/bench_runtime --ckpt $(GEN)/init_checkpoint.pt \
	  --obj-dir $(RT_OBJ)
