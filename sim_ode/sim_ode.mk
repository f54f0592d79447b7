# Flags query pkg-config with '=' (expanded in the recipe, after `make deps` has installed it), never ':='.
# The free-floating simulator: libffsim.so (C ABI), ffsim-rollout, the reference-dynamics self-test.
SIM_CXXFLAGS  = -std=c++17 $(CXXFLAGS) $(WARN) -fPIC $(shell pkg-config --cflags eigen3 ode tinyxml2 2>/dev/null)
SIM_LIBS      = $(shell pkg-config --libs ode tinyxml2 2>/dev/null || echo -lode -ltinyxml2) -ldl -pthread
SIM_CORE     := robot_model sim scenario_file episode_metrics reference_dynamics ffsim_capi ffsim_capi_reference
SIM_OBJS     := $(patsubst %,$(OBJ)/sim_ode/%.o,$(SIM_CORE))
SIM_HDRS     := $(wildcard sim_ode/*.hpp sim_ode/*.h)
SIM_LIB      := $(LIB)/libffsim.so
SIM_RPATH    := -Wl,-rpath,'$$ORIGIN/../lib'

$(OBJ)/sim_ode/%.o: sim_ode/%.cpp $(SIM_HDRS) | $(DEPS_STAMP)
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

ALL += $(SIM_LIB) $(BIN)/ffsim-rollout $(BIN)/reference-dynamics-test

# Physics tests: the reference's own checks, then the simulator against physics and the reference.
.PHONY: test-sim bench-sim
test-sim: $(SIM_LIB) $(BIN)/ffsim-rollout $(BIN)/reference-dynamics-test | $(DEPS_STAMP)
	$(BIN)/reference-dynamics-test sim_ode/robot/ffm_arm.urdf
	$(SAN_PY_ENV) FFSIM_LIB=$(CURDIR)/$(SIM_LIB) FFSIM_ROLLOUT=$(CURDIR)/$(BIN)/ffsim-rollout $(PY) -m pytest -q tests/sim

bench-sim: $(SIM_LIB) | $(DEPS_STAMP)
	$(PY) -m ffm.sim.studies.bench

TESTS += test-sim
BENCHES += bench-sim

# The simulator's LCM node (the only part of sim_ode/ that knows the message types).
$(OBJ)/sim_ode/ffsim_node.o: sim_ode/ffsim_node.cpp sim_ode/ffsim.h $(LCM_STAMP) | $(DEPS_STAMP)
	@mkdir -p $(dir $@)
	$(CXX) $(SIM_CXXFLAGS) $(LCM_CFLAGS) -c $< -o $@

$(BIN)/ffsim-node: $(OBJ)/sim_ode/ffsim_node.o $(SIM_LIB)
	@mkdir -p $(dir $@)
	$(CXX) $(LDFLAGS) $< -L$(LIB) -lffsim $(LCM_LIBS) $(SIM_RPATH) -o $@

ALL += $(BIN)/ffsim-node
