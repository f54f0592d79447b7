# Flight log inspection (logtools/): `make inspect LOG=runs/.../flight.lcmlog [OUT=dir]` writes the summary
# (text and JSON), CSV/NPZ per channel and the PNG figures into OUT (default: inspect/ next to the log).
# The CLI itself: `python -m ffm.logtools --help` (summary, export, plot, compare, all).
LOGTOOLS_DIR := logtools

.PHONY: inspect test-logtools
inspect: $(LCM_STAMP) | $(DEPS_STAMP)
	@test -n "$(LOG)" || { echo "usage: make inspect LOG=path/to/flight.lcmlog [OUT=dir]" >&2; exit 2; }
	$(PY) -m ffm.logtools all "$(LOG)" $(if $(OUT),-o "$(OUT)")

# Flies one lockstep episode (ffm.flight.launcher, in its own private netns) and crafts bad logs.
test-logtools: $(BIN)/ffsim-node $(BIN)/ffm-flight $(LCM_STAMP) | $(DEPS_STAMP)
	FFM_BIN=$(CURDIR)/$(BIN) $(PY) -m pytest -q tests/logtools

TESTS += test-logtools
