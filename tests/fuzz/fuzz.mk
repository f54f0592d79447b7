# libFuzzer harnesses (clang, with ASan and UBSan): LCM decoding of each message type, the runtime's
# whole input path, and the plan file's parser (ffm-flight --plan). `make fuzz` runs each for FUZZ_RUNS executions (a million by default); `make test`
# runs a short smoke (FUZZ_SMOKE_SECONDS each). The seed corpus is tests/fuzz/corpus/; runs work on a copy.
FUZZ_DIR   := tests/fuzz
FUZZ_OUT   := $(BUILD)/fuzz
FUZZ_CC    := clang
FUZZ_FLAGS := -g -O1 -fsanitize=fuzzer,address,undefined -fno-sanitize-recover=undefined
FUZZ_MSGS  := robot_state_t joint_command_t runtime_health_t episode_event_t runtime_event_t
FUZZ_HARNESSES := $(addprefix decode_,$(FUZZ_MSGS)) runtime_input plan
FUZZ_RUNS  ?= 1000000
FUZZ_SMOKE_SECONDS ?= 6

$(FUZZ_OUT)/decode_%: $(FUZZ_DIR)/fuzz_decode.c $(LCM_STAMP) | $(DEPS_STAMP)
	@mkdir -p $(dir $@)
	$(FUZZ_CC) $(FUZZ_FLAGS) -DFUZZ_MSG=$* -I$(LCM_GEN_DIR)/c $(LCM_CFLAGS) $< $(LCM_C_SRCS) $(LCM_LIBS) -o $@

$(FUZZ_OUT)/runtime_input: $(FUZZ_DIR)/fuzz_runtime_input.c $(FL_DIR)/flight_input.c $(RT_CORE_SRC) $(RT_POLICY) $(LCM_STAMP) | $(DEPS_STAMP)
	@mkdir -p $(dir $@)
	$(FUZZ_CC) $(FUZZ_FLAGS) -I$(RT_DIR) -I$(FL_DIR) $(LCM_CFLAGS) -DFFM_POLICY_HEADER='"$(abspath $(RT_POLICY))"' \
	  $< $(FL_DIR)/flight_input.c $(RT_CORE_SRC) $(RT_DIR)/ffm_policy_compiled.c $(LCM_GEN_DIR)/c/ffm_robot_state_t.c $(LCM_LIBS) -lm -o $@

$(FUZZ_OUT)/plan: $(FUZZ_DIR)/fuzz_plan.c $(BL_SRC) $(BL_HDRS) $(RT_DIR)/ffm_obs.c $(RT_DIR)/ffm_crc32.c $(BL_MODEL_H) | $(DEPS_STAMP)
	@mkdir -p $(dir $@)
	$(FUZZ_CC) $(FUZZ_FLAGS) $(BL_INC) $< $(BL_SRC) $(RT_DIR)/ffm_obs.c $(RT_DIR)/ffm_crc32.c -lm -o $@

.PHONY: fuzz fuzz-smoke
fuzz: $(addprefix $(FUZZ_OUT)/,$(FUZZ_HARNESSES))
	$(FUZZ_DIR)/run_fuzz.sh $(FUZZ_OUT) -runs=$(FUZZ_RUNS) $(FUZZ_HARNESSES)

fuzz-smoke: $(addprefix $(FUZZ_OUT)/,$(FUZZ_HARNESSES))
	$(FUZZ_DIR)/run_fuzz.sh $(FUZZ_OUT) -max_total_time=$(FUZZ_SMOKE_SECONDS) $(FUZZ_HARNESSES)

TESTS += fuzz-smoke
