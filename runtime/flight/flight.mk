# The flight runtime: the LCM adapter (ffm-flight) around the core, and the supervisor's cmocka tests.
FL_DIR    := runtime/flight
include runtime/baselines/baselines.mk
FL_CFLAGS  = $(CFLAGS) -std=c99 $(WARN) -I$(RT_DIR) -I$(FL_DIR) -I$(BL_DIR) $(LCM_CFLAGS) $(LCM_URL_CFLAGS)

# The supervisor is pure logic: libc and the generated health field list only (no LCM library).
$(RT_OBJ)/flight/flight_supervisor.o: $(FL_DIR)/flight_supervisor.c $(FL_DIR)/flight_supervisor.h $(LCM_STAMP)
	@mkdir -p $(dir $@)
	$(CC) $(CFLAGS) -std=c99 -pedantic $(WARN) $(LCM_FIELDS_CFLAGS) -c $< -o $@

$(RT_OBJ)/flight/%.o: $(FL_DIR)/%.c $(wildcard $(FL_DIR)/*.h) lcmtypes/ffm_lcm_url.h $(RT_HDRS) $(BL_HDRS) $(LCM_STAMP) | $(DEPS_STAMP)
	@mkdir -p $(dir $@)
	$(CC) $(FL_CFLAGS) -c $< -o $@

# The generated LCM C sources, compiled once for the adapter.
$(RT_OBJ)/lcm/%.o: $(LCM_GEN_DIR)/c/%.c $(LCM_STAMP)
	@mkdir -p $(dir $@)
	$(CC) $(CFLAGS) -std=gnu99 $(LCM_CFLAGS) -c $< -o $@

FL_LCM_OBJS = $(patsubst $(LCM_GEN_DIR)/c/%.c,$(RT_OBJ)/lcm/%.o,$(LCM_C_SRCS))
FL_CORE_OBJS = $(RT_CORE_OBJ) $(RT_OBJ)/flight/flight_supervisor.o $(RT_OBJ)/flight/flight_input.o $(BL_OBJS)
# ffm-flight's own parts: main and options, the loop, the LCM adapter, the controller table and controllers.
FL_CONTROLLERS := controller controller_mlp controller_baseline controller_pd_ik controller_resolved_rate controller_hold_avoid controller_plan controller_policy_hold controller_mlp_hold controller_mlp_rate
FL_APP_OBJS = $(addprefix $(RT_OBJ)/flight/,ffm_flight.o flight_loop.o flight_lcm.o $(addsuffix .o,$(FL_CONTROLLERS)))

$(BIN)/ffm-flight: $(FL_APP_OBJS) $(FL_CORE_OBJS) $(RT_OBJ)/policy_default.o $(FL_LCM_OBJS)
	@mkdir -p $(dir $@)
	$(CC) $(LDFLAGS) $^ $(LCM_LIBS) -lm -o $@

# A flight runtime with another policy header compiled in: make flight-policy POLICY_HEADER=path.h
# -> $(BUILD)/policy/<name>/ffm-flight (a header is compile-time; this is how POLICY= flies it), or into
# FLIGHT_POLICY_DIR=dir when given: the launcher (ffm.flight.launcher) builds each run's runtime into that
# run's own folder, so two runs of headers with the same name never fly each other's policy.
POLICY_HEADER ?=
FLIGHT_POLICY_DIR ?=
FL_CUSTOM_DIR = $(or $(FLIGHT_POLICY_DIR),$(BUILD)/policy/$(basename $(notdir $(POLICY_HEADER))))
.PHONY: flight-policy
flight-policy: $(FL_CORE_OBJS) $(FL_LCM_OBJS) $(FL_APP_OBJS)
	@test -n "$(POLICY_HEADER)" || { echo "flight-policy: set POLICY_HEADER=path/to/policy.h" >&2; exit 2; }
	@mkdir -p $(FL_CUSTOM_DIR)
	$(CC) $(RT_CFLAGS) -DFFM_POLICY_HEADER='"$(abspath $(POLICY_HEADER))"' -c $(RT_DIR)/ffm_policy_compiled.c -o $(FL_CUSTOM_DIR)/policy.o
	$(CC) $(LDFLAGS) $(FL_APP_OBJS) $(FL_CORE_OBJS) $(FL_CUSTOM_DIR)/policy.o $(FL_LCM_OBJS) $(LCM_LIBS) -lm -o $(FL_CUSTOM_DIR)/ffm-flight.tmp
	@# fail fast: a header whose weights do not match its CRC-32 (or layout, shape) is refused here, not mid-flight
	@$(FL_CUSTOM_DIR)/ffm-flight.tmp --check >/dev/null || { rm -f $(FL_CUSTOM_DIR)/ffm-flight.tmp; \
	  echo "flight-policy: $(POLICY_HEADER) fails the start-up checks: not built" >&2; exit 3; }
	@mv -f $(FL_CUSTOM_DIR)/ffm-flight.tmp $(FL_CUSTOM_DIR)/ffm-flight
	@echo $(FL_CUSTOM_DIR)/ffm-flight

ALL += $(BIN)/ffm-flight

$(BIN)/tests/test_flight_supervisor: tests/flight/test_supervisor.c $(RT_OBJ)/flight/flight_supervisor.o $(FL_DIR)/flight_supervisor.h
	@mkdir -p $(dir $@)
	$(CC) $(CFLAGS) -std=c99 $(WARN) -I$(FL_DIR) $(LCM_FIELDS_CFLAGS) $< $(RT_OBJ)/flight/flight_supervisor.o $(LDFLAGS) -lcmocka -o $@

$(BIN)/tests/test_lcm_url: tests/flight/test_lcm_url.c lcmtypes/ffm_lcm_url.h
	@mkdir -p $(dir $@)
	$(CC) $(CFLAGS) -std=c99 -pedantic $(WARN) $(LCM_URL_CFLAGS) $< $(LDFLAGS) -lcmocka -o $@

.PHONY: test-flight
test-flight: $(BIN)/tests/test_flight_supervisor $(BIN)/tests/test_lcm_url $(BIN)/tests/test_baselines $(BIN)/tests/test_plan \
             $(BIN)/tests/test_handover $(BIN)/ffm-flight $(BIN)/ffm-act
	$(BIN)/tests/test_flight_supervisor
	$(BIN)/tests/test_lcm_url
	FL_BUILD=$(BUILD) tests/flight/test_policy_integrity.sh
	FL_BUILD=$(BUILD) tests/flight/test_write_errors.sh
	$(BIN)/tests/test_baselines
	$(BIN)/tests/test_plan
	$(BIN)/tests/test_handover
	FL_BUILD=$(BUILD) tests/flight/test_plan_cli.sh

TESTS += test-flight

# issue 16: the same real-time flight without and with --rt-priority, idle and under load (docs/flight.md)
FLIGHT_BENCH_TICKS ?= 1200
.PHONY: bench-flight
bench-flight: $(BIN)/ffm-flight $(BIN)/ffsim-node $(LCM_STAMP) | $(DEPS_STAMP)
	FFM_BIN=$(CURDIR)/$(BIN) FFM_LCM_PY=$(CURDIR)/$(LCM_GEN_DIR)/python tools/netns_run.sh $(PY) -m ffm.flight.bench --ticks $(FLIGHT_BENCH_TICKS)

BENCHES += bench-flight

# Static analysis (make lint): tests/lint/lint.mk.

# Not part of the tests: 30 minutes of real-time episodes, RSS sampled, then valgrind (docs/reliability.md).
.PHONY: soak
soak: $(BIN)/ffm-flight $(BIN)/ffsim-node | $(DEPS_STAMP)
	SOAK_SECONDS=$(or $(SOAK_SECONDS),1800) BIN=$(BIN) tools/soak.sh

# Not part of the tests (issue 16): SOAK_EPISODES (360: 144,000 control cycles, one hour at 40 Hz) real-time
# episodes back to back under load with --rt-priority; deadline misses, slips, compute p99.9, RSS at start
# and end (docs/flight.md). SOAK_LOAD=0 without the hogs, SOAK_LOG=1 records the log too, SOAK_DIR=dir.
.PHONY: soak-rt
soak-rt: $(BIN)/ffm-flight $(BIN)/ffsim-node $(LCM_STAMP) | $(DEPS_STAMP)
	SOAK_EPISODES=$(or $(SOAK_EPISODES),360) BIN=$(BIN) PY=$(PY) FFM_LCM_PY=$(CURDIR)/$(LCM_GEN_DIR)/python tools/soak.sh
