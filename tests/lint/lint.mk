# make lint: static analysis of the C core and the flight adapter (cppcheck, clang-tidy), and MISRA C:2012
# over the core (cppcheck's MISRA addon; deviations in tests/lint/misra_deviations.txt, each explained in
# runtime/README.md). Included by the top-level Makefile after the parts whose sources it names
# (runtime/runtime.mk, runtime/flight/flight.mk).

# The weights header (ffm_policy_compiled.c) is data, not code, and left out: 150 k floats only slow the
# analyzers down.
LINT_SRCS := $(RT_DIR)/ffm_obs.c $(RT_DIR)/ffm_mlp.c $(RT_DIR)/ffm_mlp_q8.c $(RT_DIR)/ffm_crc32.c $(RT_DIR)/ffm_policy.c \
             $(FL_DIR)/flight_supervisor.c $(FL_DIR)/flight_input.c $(FL_DIR)/ffm_flight.c $(FL_DIR)/flight_loop.c \
             $(FL_DIR)/flight_lcm.c $(addprefix $(FL_DIR)/,$(addsuffix .c,$(FL_CONTROLLERS))) $(BL_SRC)
CPPCHECK_FLAGS := --enable=warning,style,performance,portability --std=c99 --inline-suppr --error-exitcode=1 -q \
                  -I$(RT_DIR) -I$(FL_DIR) -I$(BL_DIR) -I$(BL_GEN) -I$(LCM_GEN_DIR)/c -I$(LCM_FIELDS_DIR) $(LCM_URL_CFLAGS) --suppress=missingIncludeSystem
# reserved-identifier: defining _POSIX_C_SOURCE is how POSIX asks for its declarations
TIDY_CHECKS := -*,bugprone-*,cert-*,clang-analyzer-*,misc-*,-misc-unused-parameters,-bugprone-easily-swappable-parameters,-cert-err33-c,-bugprone-reserved-identifier,-cert-dcl37-c,-cert-dcl51-cpp

# MISRA C:2012 (cppcheck's addon) over the core's four translation units and every header they include.
MISRA_SRCS := $(RT_DIR)/ffm_obs.c $(RT_DIR)/ffm_mlp.c $(RT_DIR)/ffm_mlp_q8.c $(RT_DIR)/ffm_crc32.c $(RT_DIR)/ffm_policy.c
MISRA_DEVIATIONS := tests/lint/misra_deviations.txt
MISRA_FLAGS := --addon=misra --std=c99 -q --error-exitcode=1 -I$(RT_DIR) --suppress=missingIncludeSystem

.PHONY: lint lint-misra
# Any finding printed fails (some of the addon's whole-program findings do not set the exit code).
lint-misra: | $(DEPS_STAMP)
	@out=$$(cppcheck $(MISRA_FLAGS) tests/lint/planted_misra.c 2>&1); \
	  echo "$$out" | grep -q 'misra-c2012-12.1' || { echo "lint: the MISRA addon missed the planted violation"; exit 1; }
	@for r in $$(grep -v '^#' $(MISRA_DEVIATIONS) | cut -d: -f1 | sed 's/misra-c2012-//' | sort -u); do \
	  grep -q "^| $$r |" runtime/README.md || { echo "lint: MISRA rule $$r is deviated but not in runtime/README.md's table"; exit 1; }; done
	@out=$$(cppcheck $(MISRA_FLAGS) --suppressions-list=$(MISRA_DEVIATIONS) $(MISRA_SRCS) 2>&1); rc=$$?; \
	  if [ $$rc -ne 0 ] || [ -n "$$out" ]; then echo "$$out"; echo "lint: MISRA C:2012 findings outside the deviations table"; exit 1; fi
	@echo "lint: MISRA C:2012 (cppcheck addon): runtime/core has no finding outside its deviations ($$(grep -vc '^#' $(MISRA_DEVIATIONS)) rule/file entries in $(MISRA_DEVIATIONS), each explained in runtime/README.md)"

lint: lint-misra $(LCM_STAMP) $(BL_MODEL_H) | $(DEPS_STAMP)
	@! cppcheck $(CPPCHECK_FLAGS) tests/lint/planted_bug.c >/dev/null 2>&1 || { echo "lint: cppcheck missed the planted bug"; exit 1; }
	@if clang-tidy --quiet -checks='$(TIDY_CHECKS)' --warnings-as-errors='*' tests/lint/planted_bug.c -- -std=c99 >/dev/null 2>&1; then \
	  echo "lint: clang-tidy missed the planted bug"; exit 1; fi
	cppcheck $(CPPCHECK_FLAGS) $(LINT_SRCS)
	clang-tidy --quiet -checks='$(TIDY_CHECKS)' --warnings-as-errors='*' $(LINT_SRCS) -- -std=c99 -D_POSIX_C_SOURCE=200809L -I$(RT_DIR) -I$(FL_DIR) $(BL_INC) $(LCM_CFLAGS) $(LCM_URL_CFLAGS) 2>&1 | grep -v "warnings generated" ; test $${PIPESTATUS[0]} -eq 0
	@echo "lint: cppcheck and clang-tidy clean on $(words $(LINT_SRCS)) files"

TESTS += lint
