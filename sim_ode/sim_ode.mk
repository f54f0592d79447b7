# Flags query pkg-config with '=' (expanded in the recipe, after `make deps` has installed it), never ':='.
# The free-floating simulator: libffsim.so (C ABI), ffsim-rollout, the reference-dynamics self-test.
# The verdict's thresholds: sim_ode/verdict.conf, turned into a header at build time by verdict-gen,
# which accepts only its known keys and finite numbers in range and prints the parsed values.
VERDICT_GEN_DIR := $(GEN)/sim_ode
VERDICT_HDR  := $(VERDICT_GEN_DIR)/ffsim_verdict_config.h
SIM_CXXFLAGS  = -std=c++17 $(CXXFLAGS) $(WARN) -fPIC -I$(VERDICT_GEN_DIR) $(shell pkg-config --cflags eigen3 ode tinyxml2 2>/dev/null)
SIM_LIBS      = $(shell pkg-config --libs ode tinyxml2 2>/dev/null || echo -lode -ltinyxml2) -ldl -pthread
SIM_CORE     := robot_model sim scenario_file episode_metrics reference_dynamics ffsim_capi ffsim_capi_reference
SIM_OBJS     := $(patsubst %,$(OBJ)/sim_ode/%.o,$(SIM_CORE))
SIM_HDRS     := $(wildcard sim_ode/*.hpp sim_ode/*.h)
SIM_LIB      := $(LIB)/libffsim.so
SIM_RPATH    := -Wl,-rpath,'$$ORIGIN/../lib'

$(BIN)/verdict-gen: sim_ode/verdict_gen.cpp | $(DEPS_STAMP)
	@mkdir -p $(dir $@)
	$(CXX) -std=c++17 $(CXXFLAGS) $(WARN) $(LDFLAGS) $< -o $@

$(VERDICT_HDR): sim_ode/verdict.conf $(BIN)/verdict-gen
	@mkdir -p $(dir $@)
	$(BIN)/verdict-gen sim_ode/verdict.conf $@

$(OBJ)/sim_ode/%.o: sim_ode/%.cpp $(SIM_HDRS) $(VERDICT_HDR) | $(DEPS_STAMP)
	@mkdir -p $(dir $@)
	$(CXX) $(SIM_CXXFLAGS) -c $< -o $@

$(SIM_LIB): $(SIM_OBJS)
	@mkdir -p $(dir $@)
	$(CXX) -shared $(LDFLAGS) $^ $(SIM_LIBS) -o $@

$(BIN)/ffsim-rollout: $(OBJ)/sim_ode/ffsim_rollout.o $(SIM_LIB)
	@mkdir -p $(dir $@)
	$(CXX) $(LDFLAGS) $< -L$(LIB) -lffsim $(SIM_RPATH) -o $@

$(BIN)/reference-dynamics-test: $(OBJ)/sim_ode/reference_dynamics_test.o $(OBJ)/sim_ode/reference_dynamics.o $(OBJ)/sim_ode/robot_model.o
	@mkdir -p $(dir $@)
	$(CXX) $(LDFLAGS) $^ $(SIM_LIBS) -o $@

ALL += $(SIM_LIB) $(BIN)/ffsim-rollout $(BIN)/reference-dynamics-test $(VERDICT_HDR)

# Physics tests: the reference's own checks, then the simulator against physics and the reference.
.PHONY: test-sim bench-sim
test-sim: $(SIM_LIB) $(BIN)/ffsim-rollout $(BIN)/reference-dynamics-test $(BIN)/test-verdict $(BIN)/test-command-inbox \
          $(BIN)/verdict-gen $(BIN)/ffsim-node $(BIN)/test-node-publisher $(BIN)/ffm-flight | $(DEPS_STAMP)
	$(BIN)/reference-dynamics-test sim_ode/robot/ffm_arm.urdf
	$(BIN)/test-verdict
	$(BIN)/test-command-inbox
	BIN=$(BIN) tests/sim/test_cli.sh
	BIN=$(BIN) tools/netns_run.sh tests/sim/test_node.sh
	$(SAN_PY_ENV) FFSIM_LIB=$(CURDIR)/$(SIM_LIB) FFSIM_ROLLOUT=$(CURDIR)/$(BIN)/ffsim-rollout $(PY) -m pytest -q tests/sim

bench-sim: $(SIM_LIB) | $(DEPS_STAMP)
	$(PY) -m ffm.sim.studies.bench

TESTS += test-sim
BENCHES += bench-sim

# The simulator's LCM node (the only part of sim_ode/ that knows the message types).
$(OBJ)/sim_ode/ffsim_node.o: sim_ode/ffsim_node.cpp $(SIM_HDRS) $(VERDICT_HDR) lcmtypes/ffm_lcm_url.h $(LCM_STAMP) | $(DEPS_STAMP)
	@mkdir -p $(dir $@)
	$(CXX) $(SIM_CXXFLAGS) $(LCM_CFLAGS) $(LCM_URL_CFLAGS) -c $< -o $@

$(BIN)/ffsim-node: $(OBJ)/sim_ode/ffsim_node.o $(SIM_LIB)
	@mkdir -p $(dir $@)
	$(CXX) $(LDFLAGS) $< -L$(LIB) -lffsim $(LCM_LIBS) $(SIM_RPATH) -o $@

ALL += $(BIN)/ffsim-node

# C/C++ tests of the verdict, the command inbox, the CLIs and the node (run by test-sim).
$(BIN)/test-verdict: tests/sim/test_verdict.cpp tests/sim/check.hpp $(SIM_HDRS) $(VERDICT_HDR) $(SIM_LIB)
	@mkdir -p $(dir $@)
	$(CXX) $(SIM_CXXFLAGS) -Isim_ode $(LDFLAGS) $< -L$(LIB) -lffsim -Wl,-rpath,$(CURDIR)/$(LIB) -o $@

$(BIN)/test-command-inbox: tests/sim/test_command_inbox.cpp tests/sim/check.hpp sim_ode/command_inbox.hpp $(LCM_STAMP) | $(DEPS_STAMP)
	@mkdir -p $(dir $@)
	$(CXX) $(SIM_CXXFLAGS) -Isim_ode $(LCM_CFLAGS) $(LDFLAGS) $< $(LCM_LIBS) -o $@

# A hostile and a well-behaved publisher for tests/sim/test_node.sh.
$(BIN)/test-node-publisher: tests/sim/test_node_publisher.cpp $(LCM_STAMP) | $(DEPS_STAMP)
	@mkdir -p $(dir $@)
	$(CXX) $(SIM_CXXFLAGS) $(LCM_CFLAGS) $(LDFLAGS) $< $(LCM_LIBS) -o $@
