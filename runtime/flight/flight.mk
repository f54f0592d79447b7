# The flight runtime: the LCM adapter (ffm-flight) around the core, and the supervisor's cmocka tests.
FL_DIR    := runtime/flight
FL_CFLAGS  = $(CFLAGS) -std=c99 $(WARN) -I$(RT_DIR) -I$(FL_DIR) $(LCM_CFLAGS)

$(RT_OBJ)/flight/flight_supervisor.o: $(FL_DIR)/flight_supervisor.c $(FL_DIR)/flight_supervisor.h
	@mkdir -p $(dir $@)
	$(CC) $(CFLAGS) -std=c99 -pedantic $(WARN) -c $< -o $@

$(RT_OBJ)/flight/%.o: $(FL_DIR)/%.c $(wildcard $(FL_DIR)/*.h) $(RT_HDRS) $(LCM_STAMP) | $(DEPS_STAMP)
	@mkdir -p $(dir $@)
	$(CC) $(FL_CFLAGS) -c $< -o $@

# The generated LCM C sources, compiled once for the adapter.
$(RT_OBJ)/lcm/%.o: $(LCM_GEN_DIR)/c/%.c $(LCM_STAMP)
	@mkdir -p $(dir $@)
	$(CC) $(CFLAGS) -std=gnu99 $(LCM_CFLAGS) -c $< -o $@

FL_LCM_OBJS = $(patsubst $(LCM_GEN_DIR)/c/%.c,$(RT_OBJ)/lcm/%.o,$(LCM_C_SRCS))
FL_CORE_OBJS = $(RT_CORE_OBJ) $(RT_OBJ)/flight/flight_supervisor.o $(RT_OBJ)/flight/flight_input.o

$(BIN)/ffm-flight: $(RT_OBJ)/flight/ffm_flight.o $(FL_CORE_OBJS) $(RT_OBJ)/policy_default.o $(FL_LCM_OBJS)
	@mkdir -p $(dir $@)
	$(CC) $(LDFLAGS) $^ $(LCM_LIBS) -lm -o $@

# A flight runtime with another policy header compiled in: make flight-policy POLICY_HEADER=path.h
# -> $(BUILD)/policy/<name>/ffm-flight (a header is compile-time; this is how POLICY= flies it).
POLICY_HEADER ?=
FL_CUSTOM_DIR = $(BUILD)/policy/$(basename $(notdir $(POLICY_HEADER)))
.PHONY: flight-policy
flight-policy: $(FL_CORE_OBJS) $(FL_LCM_OBJS) $(RT_OBJ)/flight/ffm_flight.o
	@test -n "$(POLICY_HEADER)" || { echo "flight-policy: set POLICY_HEADER=path/to/policy.h" >&2; exit 2; }
	@mkdir -p $(FL_CUSTOM_DIR)
	$(CC) $(RT_CFLAGS) -DFFM_POLICY_HEADER='"$(abspath $(POLICY_HEADER))"' -c $(RT_DIR)/ffm_policy_compiled.c -o $(FL_CUSTOM_DIR)/policy.o
	$(CC) $(LDFLAGS) $(RT_OBJ)/flight/ffm_flight.o $(FL_CORE_OBJS) $(FL_CUSTOM_DIR)/policy.o $(FL_LCM_OBJS) $(LCM_LIBS) -lm -o $(FL_CUSTOM_DIR)/ffm-flight
	@echo $(FL_CUSTOM_DIR)/ffm-flight

ALL += $(BIN)/ffm-flight

$(BIN)/tests/test_flight_supervisor: tests/flight/test_supervisor.c $(RT_OBJ)/flight/flight_supervisor.o $(FL_DIR)/flight_supervisor.h
	@mkdir -p $(dir $@)
	$(CC) $(CFLAGS) -std=c99 $(WARN) -I$(FL_DIR) $< $(RT_OBJ)/flight/flight_supervisor.o $(LDFLAGS) -lcmocka -o $@

.PHONY: test-flight
test-flight: $(BIN)/tests/test_flight_supervisor
	$<

TESTS += test-flight

FLIGHT_BENCH_TICKS ?= 2000
.PHONY: bench-flight
bench-flight: $(BIN)/ffm-flight $(BIN)/ffsim-node $(LCM_STAMP) | $(DEPS_STAMP)
	FFM_BIN=$(CURDIR)/$(BIN) tools/netns_run.sh $(PY) runtime/flight/bench_flight.py --ticks $(FLIGHT_BENCH_TICKS)

BENCHES += bench-flight
