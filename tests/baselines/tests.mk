# tests/baselines: cmocka tests of the baselines' C side (also run by test-flight, hence under `make
# test-san`), their parity with the simulator's reference model and with training/baselines.py (pytest,
# through build/lib/libffm_baselines.so), and a no-allocation link check. Included from runtime/baselines/baselines.mk.
BLT_DIR := tests/baselines

$(BIN)/tests/test_baselines: $(BLT_DIR)/test_baselines.c $(BL_OBJS) $(BL_CORE_OBJS) $(BL_HDRS)
	@mkdir -p $(dir $@)
	$(CC) $(CFLAGS) -std=c99 $(WARN) $(BL_INC) $(LDFLAGS) $< $(BL_OBJS) $(BL_CORE_OBJS) -o $@ -lcmocka -lm

# The plan controller's parser and tracker (runtime/baselines/ffm_plan.h); run by test-flight like the above.
$(BIN)/tests/test_plan: $(BLT_DIR)/test_plan.c $(BL_OBJS) $(BL_CORE_OBJS) $(BL_HDRS)
	@mkdir -p $(dir $@)
	$(CC) $(CFLAGS) -std=c99 $(WARN) $(BL_INC) $(LDFLAGS) $< $(BL_OBJS) $(BL_CORE_OBJS) -o $@ -lcmocka -lm

# The hand-over rule of mlp-hold (runtime/baselines/ffm_handover.h); run by test-flight like the above.
$(BIN)/tests/test_handover: $(BLT_DIR)/test_handover.c $(BL_OBJS) $(BL_CORE_OBJS) $(BL_HDRS)
	@mkdir -p $(dir $@)
	$(CC) $(CFLAGS) -std=c99 $(WARN) $(BL_INC) $(LDFLAGS) $< $(BL_OBJS) $(BL_CORE_OBJS) -o $@ -lcmocka -lm

# No allocation on any path, only libc/libm: the same rule as the core's (tests/runtime/tests.mk). sincos is
# what gcc makes of a sin and a cos of one angle. memcmp strtod snprintf: the plan file's parser
# (ffm_plan.c), which runs once at start-up; nothing on a per-tick path calls them.
BL_ALLOWED_SYMS := memcpy memset memcmp strlen strcmp sqrt acos atan2 sin cos sincos floor fmin fmax fabs fabsf tanhf \
                   strtod snprintf
.PHONY: test-baselines test-baselines-noalloc
test-baselines-noalloc: $(BL_OBJS) $(BL_CORE_OBJS)
	@def=" $$(nm --defined-only $^ | awk 'NF==3{print $$3}' | tr '\n' ' ') "; \
	undef=$$(for s in $$(nm -u $^ | awk 'NF==2{print $$2}' | sort -u); do case "$$def" in *" $$s "*) ;; *) echo $$s;; esac; done \
	  | grep -v -E '^(__asan_|__ubsan_|__sanitizer_|_GLOBAL_OFFSET_TABLE_|__stack_chk_)'); \
	bad=$$(for s in $$undef; do case " $(BL_ALLOWED_SYMS) " in *" $$s "*) ;; *) echo $$s;; esac; done); \
	if [ -n "$$bad" ]; then echo "baselines noalloc: FAIL: references outside libc/libm's allow-list: $$bad"; exit 1; fi; \
	echo "baselines noalloc: ok: the baselines reference only:" $$undef

# The cmocka binary runs in test-flight (so that `make test-san` runs it sanitized); this is the Python side.
test-baselines: $(BL_PYLIB) $(SIM_LIB) test-baselines-noalloc | $(DEPS_STAMP)
	$(SAN_PY_ENV) FFM_BASELINES_LIB=$(CURDIR)/$(BL_PYLIB) FFSIM_LIB=$(CURDIR)/$(SIM_LIB) $(PY) -m pytest -q $(BLT_DIR)

TESTS += test-baselines
