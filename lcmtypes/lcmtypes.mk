# LCM message definitions: the one home of the wire contract. C, C++ and Python are generated into
# $(GEN)/lcm by lcm-gen, never committed.
LCM_DEFS    := $(wildcard lcmtypes/*.lcm)
LCM_GEN_DIR := $(GEN)/lcm
LCM_STAMP   := $(LCM_GEN_DIR)/.stamp
# Python (ffm.lcmtypes) reads the classes this build generated, whatever BUILD is (an environment variable for
# the recipes, not a path edit).
export FFM_LCM_PY := $(abspath $(LCM_GEN_DIR)/python)
LCM_C_SRCS   = $(patsubst lcmtypes/%.lcm,$(LCM_GEN_DIR)/c/ffm_%.c,$(LCM_DEFS))
LCM_CFLAGS   = -I$(LCM_GEN_DIR)/c -I$(LCM_GEN_DIR)/cpp -I$(LCM_GEN_DIR)/fields $(shell pkg-config --cflags lcm 2>/dev/null)
LCM_LIBS     = $(shell pkg-config --libs lcm 2>/dev/null || echo -llcm)
# The one LCM URL check (ffm_lcm_url.h, header-only C99/C++): ffm-flight and ffsim-node add this to their flags.
LCM_URL_CFLAGS := -Ilcmtypes

# X-macro field lists of every message (lcmtypes/gen_fields.py, stdlib python): $(LCM_FIELDS_DIR)/ffm_<type>_fields.h
LCM_FIELDS_DIR    := $(LCM_GEN_DIR)/fields
LCM_FIELDS_CFLAGS := -I$(LCM_FIELDS_DIR)

$(LCM_STAMP): $(LCM_DEFS) lcmtypes/lcmtypes.mk lcmtypes/gen_fields.py | $(DEPS_STAMP)
	@rm -rf $(LCM_GEN_DIR) && mkdir -p $(LCM_GEN_DIR)/c $(LCM_GEN_DIR)/cpp $(LCM_GEN_DIR)/python
	lcm-gen -c --c-cpath $(LCM_GEN_DIR)/c --c-hpath $(LCM_GEN_DIR)/c $(LCM_DEFS)
	lcm-gen -x --cpp-hpath $(LCM_GEN_DIR)/cpp $(LCM_DEFS)
	lcm-gen -p --ppath $(LCM_GEN_DIR)/python $(LCM_DEFS)
	/usr/bin/python3 lcmtypes/gen_fields.py $(LCM_FIELDS_DIR) $(LCM_DEFS)
	@touch $@

$(LCM_C_SRCS): $(LCM_STAMP)

.PHONY: lcmtypes
lcmtypes: $(LCM_STAMP)
ALL += $(LCM_STAMP)

.PHONY: test-lcmtypes
test-lcmtypes: | $(DEPS_STAMP)
	$(PY) -m pytest -q tests/lcmtypes

TESTS += test-lcmtypes
