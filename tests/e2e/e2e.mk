# End-to-end tests of the flight loop over LCM, inside a private network namespace (with PYTEST_PAR, one
# per pytest-xdist worker: tests/e2e/conftest.py).
E2E_DIR := tests/e2e

$(BIN)/tests/inproc_rollout: $(E2E_DIR)/inproc_rollout.c $(RT_CORE_OBJ) $(RT_OBJ)/policy_default.o $(BL_OBJS) $(SIM_LIB)
	@mkdir -p $(dir $@)
	$(CC) $(CFLAGS) -std=c99 $(WARN) -I$(RT_DIR) $(BL_INC) -Isim_ode $< $(RT_CORE_OBJ) $(RT_OBJ)/policy_default.o $(BL_OBJS) -L$(LIB) -lffsim -Wl,-rpath,'$$ORIGIN/../../lib' -lm -o $@

.PHONY: test-e2e
test-e2e: $(BIN)/ffsim-node $(BIN)/ffm-flight $(BIN)/tests/inproc_rollout $(LCM_STAMP) | $(DEPS_STAMP)
	FFM_BIN=$(CURDIR)/$(BIN) tools/netns_run.sh $(PY) -m pytest -q $(PYTEST_PAR) $(E2E_DIR)

TESTS += test-e2e

# The flight launcher (ffm.flight.launcher, `make run`): each test flight makes its own private network
# namespace, so these run outside one. make run's test goes through the top-level Makefile.
.PHONY: test-launcher
test-launcher: $(BIN)/ffsim-node $(BIN)/ffm-flight $(LCM_STAMP) | $(DEPS_STAMP)
	FFM_BIN=$(CURDIR)/$(BIN) $(PY) -m pytest -q tests/flight_launcher

TESTS += test-launcher
