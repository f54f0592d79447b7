# runtime/baselines/: the classical controllers ffm-flight flies instead of the policy (--controller pd-ik |
# resolved-rate | hold-avoid | plan), their kinematics, the plan file's parser and tracker (ffm_plan.h), and the
# robot model generated from the URDF at build time (never committed, never typed by hand). Included from
# runtime/flight/flight.mk; the tests are tests/baselines/.
BL_DIR      := runtime/baselines
BL_GEN      := $(GEN)/baselines
BL_URDF     := sim_ode/robot/ffm_arm.urdf
BL_MODEL_H  := $(BL_GEN)/ffm_robot_model_urdf.h
BL_GEN_TOOL := $(BIN)/tools/ffm-robot-model-gen
BL_SRCS     := ffm_linalg ffm_kinematics ffm_clearance ffm_baselines ffm_robot_model ffm_plan ffm_handover
BL_SRC      := $(addprefix $(BL_DIR)/,$(addsuffix .c,$(BL_SRCS)))
BL_OBJS     := $(addprefix $(RT_OBJ)/baselines/,$(addsuffix .o,$(BL_SRCS)))
BL_HDRS     := $(wildcard $(BL_DIR)/*.h)
BL_INC      := -I$(BL_DIR) -I$(RT_DIR) -I$(BL_GEN)
# The core's rule: strict C99, no extensions, warnings are errors.
BL_CFLAGS    = $(CFLAGS) $(RT_STD) $(BL_INC)
# What they need of the core: the plausible ranges (ffm_obs.c) and the CRC-32.
BL_CORE_OBJS := $(RT_OBJ)/ffm_obs.o $(RT_OBJ)/ffm_crc32.o
# Python loads this one (tests/baselines/): always without sanitizers, like libffm_obs.so.
BL_PYLIB    := build/lib/libffm_baselines.so

# The generator (beside the robot model it reads, sim_ode/robot/) parses the URDF with the simulator's
# parser, so both read the same robot.
$(BL_GEN_TOOL): sim_ode/robot/gen_robot_model.cpp $(OBJ)/sim_ode/robot_model.o sim_ode/robot_model.hpp | $(DEPS_STAMP)
	@mkdir -p $(dir $@)
	$(CXX) $(SIM_CXXFLAGS) -Isim_ode $(LDFLAGS) $< $(OBJ)/sim_ode/robot_model.o $(SIM_LIBS) -o $@

$(BL_MODEL_H): $(BL_GEN_TOOL) $(BL_URDF)
	@mkdir -p $(dir $@)
	$(BL_GEN_TOOL) $(BL_URDF) $@

$(RT_OBJ)/baselines/%.o: $(BL_DIR)/%.c $(BL_HDRS) $(RT_HDRS) $(BL_MODEL_H)
	@mkdir -p $(dir $@)
	$(CC) $(BL_CFLAGS) -fstack-usage -c $< -o $@

$(BL_PYLIB): $(BL_SRC) $(RT_DIR)/ffm_obs.c $(RT_DIR)/ffm_crc32.c $(BL_HDRS) $(RT_HDRS) $(BL_MODEL_H)
	@mkdir -p $(dir $@)
	$(CC) $(OPT) -g $(RT_STD) $(BL_INC) -fPIC -shared $(BL_SRC) $(RT_DIR)/ffm_obs.c $(RT_DIR)/ffm_crc32.c -o $@ -lm

ALL += $(BL_MODEL_H) $(BL_PYLIB)

include tests/baselines/tests.mk
