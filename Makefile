# ffm top-level build. `make` builds everything, `make test` runs every test, `make deps` installs
# what a fresh Debian 12 lacks. Each part owns a fragment (<part>/<part>.mk) that adds to ALL, TESTS, BENCHES.
SHELL := /bin/bash
.DEFAULT_GOAL := all

BUILD    := build
BIN      := $(BUILD)/bin
LIB      := $(BUILD)/lib
OBJ      := $(BUILD)/obj
GEN      := $(BUILD)/gen
VENV     := .venv
PY       := $(VENV)/bin/python
DEPS_STAMP := $(BUILD)/.deps-ok

CC       ?= gcc
CXX      ?= g++
OPT      ?= -O2
WARN     := -Wall -Wextra -Werror
CFLAGS   ?= $(OPT) -g
CXXFLAGS ?= $(OPT) -g
SAN      ?=
# SAN=1 builds everything with ASan + UBSan into build-san/ (see `make test-san`)
ifeq ($(SAN),1)
  BUILD  := build-san
  BIN    := $(BUILD)/bin
  LIB    := $(BUILD)/lib
  OBJ    := $(BUILD)/obj
  GEN    := $(BUILD)/gen
  DEPS_STAMP := build/.deps-ok
  SANFLAGS := -fsanitize=address,undefined -fno-sanitize-recover=undefined -fno-omit-frame-pointer
  CFLAGS   += $(SANFLAGS)
  # GCC 12's vptr check crashes inside itself on lcm-cpp's member-pointer callback (a segfault in the
  # instrumentation, seen in ffsim-node); every other UBSan check stays on.
  CXXFLAGS += $(SANFLAGS) -fno-sanitize=vptr
  LDFLAGS  += $(SANFLAGS)
  # Python cannot load a sanitized library unless the runtimes are preloaded; Python's own allocations
  # are not ours to judge, so leak checking is off there (it stays on for the C and C++ executables).
  SAN_PY_ENV = LD_PRELOAD="$$($(CC) -print-file-name=libasan.so) $$($(CC) -print-file-name=libubsan.so)" ASAN_OPTIONS=detect_leaks=0
endif

# The Python parts are one installed package, `ffm` (pyproject.toml), installed editable by `make deps`.
# PYTEST_PAR: how the Python test directories whose tests need nothing shared (each flight makes its own
# network namespace, each test its own tmp_path) spread over the cores: one worker per core, a module's
# tests (and its module-scoped fixtures) in one worker. PYTEST_PAR= runs them in one process.
PYTEST_PAR ?= -n $(shell nproc) --dist loadfile

ALL     :=
TESTS   :=
BENCHES :=

# Dependencies first: every build target waits for the stamp, which `make deps` writes.
$(DEPS_STAMP): tools/deps.sh
	@tools/deps.sh
	@mkdir -p $(dir $@) && touch $@

.PHONY: deps
deps:
	@tools/deps.sh
	@mkdir -p build && touch $(DEPS_STAMP)

include lcmtypes/lcmtypes.mk
include sim_ode/sim_ode.mk
include runtime/runtime.mk
include runtime/flight/flight.mk
include export/export.mk
include training/training.mk
include training/eval_set.mk
include training/time_optimal.mk
include tests/e2e/e2e.mk
include logtools/logtools.mk
include tests/fuzz/fuzz.mk
include tests/lint/lint.mk
include tests/loaded.mk

.PHONY: all test bench clean help run test-san
all: $(ALL)

# The README's first command: one flight of the paper's scenario with the shipped policy, over LCM in a
# private network namespace, by the flight launcher (python -m ffm.flight.launcher --help). MODE=realtime|lockstep
# NOISE=0|1 NOISE_FRAME=ee|inertial SEED=N CONTROLLER=mlp|pd-ik|resolved-rate|hold-avoid|plan|mlp-hold|mlp-rate (default: the
# policy's own: mlp for a torque policy, mlp-rate for a joint-rate one) POLICY=file.h|file.pt
# SCENARIO=file RUN_DIR=dir TIMEOUT=s RT_PRIORITY=N COMPUTE_BUDGET_MS=ms (real time: the node's wait for each
# command) ACTUATION_DELAY_MS=ms|measured (the node's plant delay model) OBSTACLE_RADIUS=m|scenario (hold-avoid)
# PLAN=file (CONTROLLER=plan: a plan file of time_optimal --plans for SCENARIO).
# Exit 0: the episode succeeded, 1: it failed, 2: the flight did not run.
# The values reach the launcher through the environment, never re-parsed by the shell.
run: export FFM_RUN_ARGS_MODE := $(or $(MODE),realtime)
run: export FFM_RUN_ARGS_NOISE := $(or $(NOISE),0)
run: export FFM_RUN_ARGS_NOISE_FRAME := $(or $(NOISE_FRAME),ee)
run: export FFM_RUN_ARGS_SEED := $(or $(SEED),0)
run: export FFM_RUN_ARGS_CONTROLLER := $(CONTROLLER)
run: export FFM_RUN_ARGS_POLICY := $(POLICY)
run: export FFM_RUN_ARGS_SCENARIO := $(SCENARIO)
run: export FFM_RUN_ARGS_RUN_DIR := $(RUN_DIR)
run: export FFM_RUN_ARGS_TIMEOUT := $(or $(TIMEOUT),600)
run: export FFM_RUN_ARGS_RT_PRIORITY := $(or $(RT_PRIORITY),0)
run: export FFM_RUN_ARGS_COMPUTE_BUDGET_MS := $(or $(COMPUTE_BUDGET_MS),5)
run: export FFM_RUN_ARGS_ACTUATION_DELAY_MS := $(or $(ACTUATION_DELAY_MS),0)
run: export FFM_RUN_ARGS_OBSTACLE_RADIUS := $(OBSTACLE_RADIUS)
run: export FFM_RUN_ARGS_PLAN := $(PLAN)
run: all
	@$(PY) -m ffm.flight.launcher --mode "$$FFM_RUN_ARGS_MODE" --noise "$$FFM_RUN_ARGS_NOISE" \
	  --noise-frame "$$FFM_RUN_ARGS_NOISE_FRAME" --seed "$$FFM_RUN_ARGS_SEED" --controller "$$FFM_RUN_ARGS_CONTROLLER" \
	  --policy "$$FFM_RUN_ARGS_POLICY" --scenario "$$FFM_RUN_ARGS_SCENARIO" --run-dir "$$FFM_RUN_ARGS_RUN_DIR" \
	  --timeout "$$FFM_RUN_ARGS_TIMEOUT" --rt-priority "$$FFM_RUN_ARGS_RT_PRIORITY" \
	  --compute-budget-ms "$$FFM_RUN_ARGS_COMPUTE_BUDGET_MS" --actuation-delay-ms "$$FFM_RUN_ARGS_ACTUATION_DELAY_MS" \
	  --obstacle-radius "$$FFM_RUN_ARGS_OBSTACLE_RADIUS" --plan "$$FFM_RUN_ARGS_PLAN" \
	  --bin "$(CURDIR)/$(BIN)"

test: $(TESTS)
	@echo "make test: all tests passed"

bench: $(BENCHES)

# The C and C++ parts built with ASan + UBSan (into build-san/), running their tests: the runtime core,
# the flight supervisor, the simulator's physics tests and the end-to-end flight tests. Any report fails it.
test-san:
	$(MAKE) SAN=1 test-runtime-core test-runtime-parity test-flight test-sim test-e2e test-native-san
	@echo "make test-san: no sanitizer report"

clean:
	rm -rf build build-san

help:
	@echo "make deps    install apt packages and the .venv (idempotent)"
	@echo "make         build everything into build/"
	@echo "make run     fly one episode over LCM (MODE=realtime|lockstep NOISE=0|1 POLICY=... RUN_DIR=...)"
	@echo "make inspect LOG=... [OUT=dir]  summary, CSV/NPZ, figures, flight.mcap and replay.html of a flight log"
	@echo "make viewer-shot LOG=... [OUT=png]  the log's MCAP in Rerun's web viewer, a screenshot (docs/logs.md)"
	@echo "make test    run every test (installs and builds what is missing)"
	@echo "make test-san  the C/C++ tests under ASan + UBSan"
	@echo "make fuzz    a million libFuzzer executions per harness"
	@echo "make bench   print benchmark ratios measured in one run"
	@echo "make clean   remove build products"
