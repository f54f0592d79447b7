# tests/runtime: cmocka tests of the core, parity with PyTorch (x86 and 32-bit ARM under qemu-arm),
# no-allocation link check, strict-C99 compile checks, compile-time layout check, pytest of the Python side.
# Included from runtime/runtime.mk.

RTT_DIR  := tests/runtime
RTT_BIN  := $(BIN)/tests
RTT_CFLAGS := $(CFLAGS) -std=c99 $(WARN) -D_POSIX_C_SOURCE=200809L -I$(RT_DIR) -I$(RTT_DIR)
RT_CORE_OBJS_DEFAULT := $(RT_CORE_OBJ) $(RT_OBJ)/policy_default.o
ARM_LINUX_CC ?= arm-linux-gnueabihf-gcc
QEMU_ARM  ?= qemu-arm
ARM_NONE_CC ?= arm-none-eabi-gcc
ARM_NONE_SIZE ?= arm-none-eabi-size

$(RTT_BIN)/test_runtime_core: $(RTT_DIR)/test_core.c $(RT_CORE_OBJS_DEFAULT) $(RT_HDRS)
	@mkdir -p $(dir $@)
	$(CC) $(RTT_CFLAGS) $(LDFLAGS) $< $(RT_CORE_OBJS_DEFAULT) -o $@ -lcmocka -lm

# ---- parity fixture: a seeded checkpoint with saturating weights and non-trivial normalization ----
$(GEN)/parity_checkpoint.pt: export/make_init_checkpoint.py export/ffm_checkpoint.py $(RT_PYLIB) | $(DEPS_STAMP)
	@mkdir -p $(dir $@)
	$(RT_PYENV) $(PY) -m ffm.export.make_init_checkpoint --seed 1 --gain 3 --norm ranges --out $@

$(GEN)/parity_policy.h: $(GEN)/parity_checkpoint.pt $(RT_EXPORT) $(RT_PYLIB)
	$(PY) -m ffm.export.ffm_export $< -o $@ --obs-lib $(RT_PYLIB)

# States recorded from the simulator (noisy episodes), so parity also covers what a flight sees.
$(GEN)/recorded_states.npy: $(RTT_DIR)/record_sim_states.py $(SIM_LIB) $(RT_PYLIB)
	@mkdir -p $(dir $@)
	$(SAN_PY_ENV) $(RT_PYENV) FFSIM_LIB=$(CURDIR)/$(SIM_LIB) $(PY) $(RTT_DIR)/record_sim_states.py --out $@

$(GEN)/parity_cases.bin: $(RTT_DIR)/make_parity_cases.py $(GEN)/parity_checkpoint.pt $(RT_PYLIB) $(GEN)/recorded_states.npy
	$(RT_PYENV) $(PY) $(RTT_DIR)/make_parity_cases.py --ckpt $(GEN)/parity_checkpoint.pt --out $@ --recorded $(GEN)/recorded_states.npy

RTT_PARITY_SRC := $(RTT_DIR)/parity_common.c $(RT_CORE_SRC) $(RT_DIR)/ffm_policy_compiled.c
RTT_PARITY_DEF := -DFFM_POLICY_HEADER='"$(abspath $(GEN)/parity_policy.h)"'

$(RTT_BIN)/test_runtime_parity: $(RTT_DIR)/test_parity.c $(RTT_DIR)/parity_common.c $(RTT_DIR)/parity_common.h \
		$(RT_CORE_OBJ) $(RT_OBJ)/policy_parity.o
	@mkdir -p $(dir $@)
	$(CC) $(RTT_CFLAGS) $(LDFLAGS) $(RTT_DIR)/test_parity.c $(RTT_DIR)/parity_common.c $(RT_CORE_OBJ) \
		$(RT_OBJ)/policy_parity.o -o $@ -lcmocka -lm

# 32-bit ARM Linux (hard float), static so qemu-arm needs no sysroot. Same sources, same flags as x86.
$(RTT_BIN)/parity_arm: $(RTT_DIR)/parity_main.c $(RTT_PARITY_SRC) $(RTT_DIR)/parity_common.h $(RT_HDRS) \
		$(GEN)/parity_policy.h
	@mkdir -p $(dir $@)
	$(ARM_LINUX_CC) $(OPT) -std=c99 -pedantic $(WARN) -D_POSIX_C_SOURCE=200809L -I$(RT_DIR) -I$(RTT_DIR) \
		$(RTT_PARITY_DEF) -static $< $(RTT_PARITY_SRC) -o $@ -lm

$(RTT_BIN)/test_runtime_int8: $(RTT_DIR)/test_int8.c $(RT_CORE_OBJ) $(RT_OBJ)/policy_int8.o $(RT_HDRS)
	@mkdir -p $(dir $@)
	$(CC) $(RTT_CFLAGS) $(LDFLAGS) $< $(RT_CORE_OBJ) $(RT_OBJ)/policy_int8.o -o $@ -lcmocka -lm

.PHONY: test-runtime-core test-runtime-parity test-runtime-noalloc test-runtime-strict test-runtime-layout
# The fp32 and the int8 builds' cmocka tests (make test-san runs both under ASan + UBSan).
test-runtime-core: $(RTT_BIN)/test_runtime_core $(RTT_BIN)/test_runtime_int8
	$(RTT_BIN)/test_runtime_core
	$(RTT_BIN)/test_runtime_int8

test-runtime-parity: $(RTT_BIN)/test_runtime_parity $(GEN)/parity_cases.bin
	$< $(GEN)/parity_cases.bin $(GEN)/parity_actions_x86.bin

# No allocation on any path: the core's objects (with the compiled-in policy) may reference only this
# libc/libm list; malloc & co. are named explicitly so the failure says what went wrong.
RT_ALLOWED_SYMS := memcpy memset sqrt acos tanhf fabs fabsf
test-runtime-noalloc: $(RT_CORE_OBJS_DEFAULT)
	@def=" $$(nm --defined-only $^ | awk 'NF==3{print $$3}' | tr '\n' ' ') "; \
	undef=$$(for s in $$(nm -u $^ | awk 'NF==2{print $$2}' | sort -u); do case "$$def" in *" $$s "*) ;; *) echo $$s;; esac; done \
	  | grep -v -E '^(__asan_|__ubsan_|__sanitizer_|_GLOBAL_OFFSET_TABLE_|__stack_chk_)'); \
	bad=$$(for s in $$undef; do case " $(RT_ALLOWED_SYMS) " in *" $$s "*) ;; *) echo $$s;; esac; done); \
	alloc=$$(echo "$$undef" | grep -E '^(malloc|calloc|realloc|free|aligned_alloc|posix_memalign|alloca|sbrk|mmap)$$' || true); \
	if [ -n "$$alloc" ]; then echo "noalloc: FAIL: the core references $$alloc"; exit 1; fi; \
	if [ -n "$$bad" ]; then echo "noalloc: FAIL: the core references symbols outside libc/libm's allow-list: $$bad"; exit 1; fi; \
	echo "noalloc: ok: the core references only:" $$undef

# The core and an exported header compile cleanly under strict C99 with both compilers.
test-runtime-strict: $(RT_POLICY)
	@for cc in gcc clang; do \
	  command -v $$cc >/dev/null || { echo "strict: $$cc not installed, skipped"; continue; }; \
	  $$cc -std=c99 -pedantic -Wall -Wextra -Werror -fsyntax-only -I$(RT_DIR) \
	    -DFFM_POLICY_HEADER='"$(abspath $(RT_POLICY))"' $(RT_CORE_SRC) $(RT_DIR)/ffm_policy_compiled.c || exit 1; \
	  echo "strict: ok: core + $(RT_POLICY) with $$cc -std=c99 -pedantic -Wall -Wextra -Werror"; \
	done

# A header exported for another layout version must not compile (#error), and must say why.
test-runtime-layout: $(RT_POLICY)
	@mkdir -p $(GEN)/layout_check
	@sed 's/^#define FFM_POLICY_LAYOUT_VERSION .*/#define FFM_POLICY_LAYOUT_VERSION 999/' $(RT_POLICY) \
	  > $(GEN)/layout_check/wrong_version.h
	@if $(CC) -std=c99 -I$(RT_DIR) -DFFM_POLICY_HEADER='"$(abspath $(GEN)/layout_check/wrong_version.h)"' \
	    -c $(RT_DIR)/ffm_policy_compiled.c -o $(GEN)/layout_check/x.o 2> $(GEN)/layout_check/err.txt; then \
	  echo "layout: FAIL: a header with layout version 999 compiled"; exit 1; fi
	@grep -q "layout version differs" $(GEN)/layout_check/err.txt || { cat $(GEN)/layout_check/err.txt; exit 1; }
	@echo "layout: ok: a header with the wrong layout version is refused at compile time"

# ---- 32-bit ARM parity under emulation ----
test-runtime-arm: $(GEN)/parity_cases.bin test-runtime-parity
	@if ! command -v $(ARM_LINUX_CC) >/dev/null || ! command -v $(QEMU_ARM) >/dev/null; then \
	  echo "arm: SKIPPED: $(ARM_LINUX_CC) or $(QEMU_ARM) missing (apt-get install gcc-arm-linux-gnueabihf qemu-user)"; \
	  [ -z "$$FFM_REQUIRE_ARM" ] || exit 1; \
	else $(MAKE) --no-print-directory $(RTT_BIN)/parity_arm && \
	  $(QEMU_ARM) $(RTT_BIN)/parity_arm $(GEN)/parity_cases.bin $(GEN)/parity_actions_x86.bin; fi

# ---- Cortex-M7 (FPU) cross build of the core with the shipped header: text, data, bss ----
RT_M7_FLAGS := -mcpu=cortex-m7 -mfpu=fpv5-d16 -mfloat-abi=hard -mthumb -O2 -ffunction-sections -fdata-sections
cross: $(RT_POLICY)
	@command -v $(ARM_NONE_CC) >/dev/null || { echo "cross: $(ARM_NONE_CC) missing (apt-get install gcc-arm-none-eabi libnewlib-arm-none-eabi)"; exit 1; }
	@mkdir -p $(BUILD)/cross
	@for f in $(RT_CORE); do \
	  $(ARM_NONE_CC) $(RT_M7_FLAGS) -std=c99 -pedantic $(WARN) -I$(RT_DIR) -c $(RT_DIR)/$$f.c -o $(BUILD)/cross/$$f.o || exit 1; done
	@$(ARM_NONE_CC) $(RT_M7_FLAGS) -std=c99 -pedantic $(WARN) -I$(RT_DIR) -DFFM_POLICY_HEADER='"$(abspath $(RT_POLICY))"' \
	  -c $(RT_DIR)/ffm_policy_compiled.c -o $(BUILD)/cross/policy.o
	@$(ARM_NONE_CC) $(RT_M7_FLAGS) -std=c99 -pedantic $(WARN) -I$(RT_DIR) -c runtime/bench/m7_main.c -o $(BUILD)/cross/m7_main.o
	@$(ARM_NONE_CC) $(RT_M7_FLAGS) --specs=nano.specs --specs=nosys.specs -Wl,--gc-sections \
	  $(BUILD)/cross/*.o -o $(BUILD)/cross/ffm_m7.elf -lm
	@echo "cross: Cortex-M7 (fpv5-d16, hard float), policy $(RT_POLICY), $(ARM_NONE_CC) -O2"
	@echo "cross: the core's objects:"
	@$(ARM_NONE_SIZE) -t $(BUILD)/cross/ffm_*.o $(BUILD)/cross/policy.o
	@echo "cross: a linked image (core + newlib-nano libm + a main that runs one tick):"
	@$(ARM_NONE_SIZE) $(BUILD)/cross/ffm_m7.elf

# test_int8.py also flies the int8 header through the C loop (lockstep, in a private network namespace).
test-runtime-py: $(RT_PYLIB) $(BIN)/ffm-act $(RT_POLICY) $(RT_POLICY_INT8) $(GEN)/bits_states.f64 $(BIN)/ffm-flight \
		$(BIN)/ffsim-node | $(DEPS_STAMP)
	$(RT_PYENV) FFM_BIN=$(CURDIR)/$(BIN) FFM_BITS_STATES=$(abspath $(GEN)/bits_states.f64) $(PY) -m pytest -q $(RTT_DIR)

test-runtime: test-runtime-core test-runtime-parity test-runtime-noalloc test-runtime-strict test-runtime-layout test-runtime-bits \
		test-runtime-bits-int8 \
		test-runtime-stack test-runtime-example \
		test-runtime-py test-runtime-arm $(BIN)/ffm-act
	@echo "test-runtime: all runtime tests passed"

# ---- bit-exact builds (runtime/README.md, "Bit-exact builds") ----
# 10,000 recorded simulator states (25 noisy episodes), as raw doubles in ffm_state order.
$(GEN)/recorded_states_10k.npy: $(RTT_DIR)/record_sim_states.py $(SIM_LIB) $(RT_PYLIB)
	@mkdir -p $(dir $@)
	$(SAN_PY_ENV) $(RT_PYENV) FFSIM_LIB=$(CURDIR)/$(SIM_LIB) $(PY) $(RTT_DIR)/record_sim_states.py --episodes 25 --out $@

$(GEN)/bits_states.f64: $(RTT_DIR)/states_to_f64.py $(GEN)/recorded_states_10k.npy $(RT_PYLIB)
	$(RT_PYENV) $(PY) $(RTT_DIR)/states_to_f64.py $(GEN)/recorded_states_10k.npy $@ --n 10000

RTT_BITS_DEPS := $(RTT_DIR)/check_bits.sh $(RTT_DIR)/bits_main.c $(RT_CORE_SRC) $(RT_DIR)/ffm_policy_compiled.c $(RT_HDRS) \
                 $(RT_POLICY) $(GEN)/bits_states.f64
.PHONY: check-bits test-runtime-bits
# The whole matrix: gcc and clang, -O0/-O2/-O3, -march=native and FMA, x86-64, armhf and aarch64 (qemu-user).
check-bits: $(RTT_BITS_DEPS)
	$(RTT_DIR)/check_bits.sh $(BUILD)/bits $(RT_POLICY) $(GEN)/bits_states.f64 10000

# The part `make test` runs: gcc -O0 against clang -O3 -march=native (the build that used to differ).
test-runtime-bits: $(RTT_BITS_DEPS)
	$(RTT_DIR)/check_bits.sh $(BUILD)/bits-quick $(RT_POLICY) $(GEN)/bits_states.f64 1000 quick

# ---- stack: painted-stack measurement of every ffm_act path against the datasheet's bound ----
# -z now: no lazy binding, whose resolver (an xsave area) would be counted as the core's.
RT_STACK_BOUND := 2048
$(RTT_BIN)/test_stack: $(RTT_DIR)/test_stack.c $(RT_CORE_OBJS_DEFAULT) $(RT_HDRS)
	@mkdir -p $(dir $@)
	$(CC) $(RTT_CFLAGS) -D_ISOC11_SOURCE $(LDFLAGS) $< $(RT_CORE_OBJS_DEFAULT) -o $@ -lm -lpthread -Wl,-z,now

# ---- the datasheet's integration example, cut from runtime/README.md between its markers, built and run ----
$(GEN)/example/integration_example.c: runtime/README.md
	@mkdir -p $(dir $@)
	@awk '/<!-- integration-example:end -->/{p=0} p && !/^```/{print} /<!-- integration-example:begin -->/{p=1}' $< > $@
	@test -s $@ || { echo "example: no integration example between the markers of runtime/README.md"; exit 1; }

$(RTT_BIN)/integration_example: $(GEN)/example/integration_example.c $(RT_CORE_OBJS_DEFAULT) $(RT_HDRS)
	@mkdir -p $(dir $@)
	$(CC) $(CFLAGS) $(RT_STD) -I$(RT_DIR) $(LDFLAGS) $< $(RT_CORE_OBJS_DEFAULT) -o $@ -lm

.PHONY: test-runtime-stack test-runtime-example
test-runtime-stack: $(RTT_BIN)/test_stack
	$< $(RT_STACK_BOUND)
	@grep -h -E 'ffm_act|ffm_obs_build|act_from_obs|ffm_mlp_forward|ffm_linear' $(RT_OBJ)/*.su | awk '{print "stack: -fstack-usage", $$0}'

test-runtime-example: $(RTT_BIN)/integration_example
	$<

# The int8 build over the same matrix (runtime/README.md, "int8"): integer sums are exact and the float parts
# keep the fp32 build's fixed order, so every build must agree here too.
.PHONY: check-bits-int8 test-runtime-bits-int8
check-bits-int8: $(RTT_BITS_DEPS) $(RT_POLICY_INT8)
	$(RTT_DIR)/check_bits.sh $(BUILD)/bits-int8 $(RT_POLICY_INT8) $(GEN)/bits_states.f64 10000

test-runtime-bits-int8: $(RTT_BITS_DEPS) $(RT_POLICY_INT8)
	$(RTT_DIR)/check_bits.sh $(BUILD)/bits-int8-quick $(RT_POLICY_INT8) $(GEN)/bits_states.f64 1000 quick
