# Flight log inspection (logtools/): `make inspect LOG=runs/.../flight.lcmlog [OUT=dir]` writes the summary
# (text and JSON), CSV/NPZ per channel, the PNG figures, flight.mcap and replay.html into OUT (default:
# inspect/ next to the log). The CLI itself: `python -m ffm.logtools --help`.
LOGTOOLS_DIR := logtools

# The replay viewer (logtools/replay/): three.js and the tools pinned by package-lock.json, installed by
# `npm ci` into $(BUILD)/replay/node_modules (generated, never in the tree), the viewer bundled by esbuild
# into $(BUILD)/replay/replay.js, which `logtools replay` inlines into each HTML file.
REPLAY_SRC  := logtools/replay
REPLAY_DIR  := $(BUILD)/replay
REPLAY_JS   := $(REPLAY_DIR)/replay.js
REPLAY_NPM  := $(REPLAY_DIR)/node_modules/.npm-ci-ok
export FFM_REPLAY_JS := $(abspath $(REPLAY_JS))

$(REPLAY_NPM): $(REPLAY_SRC)/package.json $(REPLAY_SRC)/package-lock.json | $(DEPS_STAMP)
	@mkdir -p $(REPLAY_DIR)
	cp $(REPLAY_SRC)/package.json $(REPLAY_SRC)/package-lock.json $(REPLAY_DIR)/
	cd $(REPLAY_DIR) && npm ci --ignore-scripts --no-audit --no-fund --loglevel=error
	@touch $@

$(REPLAY_JS): $(REPLAY_SRC)/src/replay.js $(REPLAY_NPM)
	NODE_PATH=$(abspath $(REPLAY_DIR)/node_modules) $(REPLAY_DIR)/node_modules/.bin/esbuild $< --bundle \
	  --format=iife --minify --target=es2020 --legal-comments=eof --log-level=warning --outfile=$@

# the headless-browser check of tests/logtools/test_replay.py, the @mcap/core read of test_mcap.py and the
# Rerun screenshot of viewer_shot.py: next to node_modules, where their imports resolve
$(REPLAY_DIR)/%.mjs: $(REPLAY_SRC)/%.mjs $(REPLAY_NPM)
	cp $< $@
REPLAY_CHECKS := $(REPLAY_DIR)/check.mjs $(REPLAY_DIR)/mcap_check.mjs $(REPLAY_DIR)/viewer_shot.mjs

.PHONY: replay-js
replay-js: $(REPLAY_JS) $(REPLAY_CHECKS)
ALL += $(REPLAY_JS) $(REPLAY_CHECKS)

.PHONY: inspect test-logtools
# OUT counts only when given on the command line or in the environment: training.mk has a default OUT of its
# own (runs/case1-seed0), which `make inspect LOG=...` without OUT took for its output folder.
logtools_given = $(if $(filter command line environment,$(origin $(1))),$($(1)),$(2))
# `all` exits 1 for a failed episode: the MCAP and the replay are still written, and the 1 is kept.
inspect: $(LCM_STAMP) $(REPLAY_JS) | $(DEPS_STAMP)
	@test -n "$(LOG)" || { echo "usage: make inspect LOG=path/to/flight.lcmlog [OUT=dir]" >&2; exit 2; }
	@out="$(call logtools_given,OUT,$(dir $(LOG))inspect)"; rc=0; \
	  $(PY) -m ffm.logtools all "$(LOG)" -o "$$out" || rc=$$?; [ $$rc -le 1 ] || exit $$rc; \
	  $(PY) -m ffm.logtools mcap "$(LOG)" -o "$$out/flight.mcap" || exit $$?; \
	  $(PY) -m ffm.logtools replay "$(LOG)" -o "$$out/replay.html" || exit $$?; \
	  exit $$rc

# Flies one lockstep episode (ffm.flight.launcher, in its own private netns) and crafts bad logs.
# test_replay.py drives Debian's chromium headless (playwright-core from $(REPLAY_DIR)).
test-logtools: $(BIN)/ffsim-node $(BIN)/ffm-flight $(LCM_STAMP) $(REPLAY_JS) $(REPLAY_CHECKS) | $(DEPS_STAMP)
	FFM_BIN=$(CURDIR)/$(BIN) $(PY) -m pytest -q $(PYTEST_PAR) tests/logtools

TESTS += test-logtools

# MCAP conversion: CPU events/s of mcap (with and without the scene) and lcmlog, as ratios to reading the log,
# in one run (python -m ffm.logtools.bench --help). LOG=path measures that log instead of a synthetic one.
.PHONY: bench-logtools
bench-logtools: $(LCM_STAMP) | $(DEPS_STAMP)
	$(PY) -m ffm.logtools.bench $(if $(LOG),--log "$(LOG)")

BENCHES += bench-logtools

# The MCAP in a real viewer: Rerun's web viewer (rerun --serve-web on 127.0.0.1) and headless chromium, both in a
# private network namespace; a screenshot, and what Rerun's MCAP loader decoded, topic by topic
# (python -m ffm.logtools.viewer_shot --help). Not part of `make test`: rerun-sdk (a 186 MB wheel) is no project
# dependency; it is installed into its own venv, RERUN_VENV (default /tmp/rerun-venv; the tool's --help says how).
.PHONY: viewer-shot
# the values reach the command through the environment, never re-parsed by the shell
viewer-shot: export FFM_VS_LOG := $(LOG)
viewer-shot: export FFM_VS_OUT := $(call logtools_given,OUT,$(dir $(LOG))rerun.png)
viewer-shot: export FFM_VS_VENV := $(or $(RERUN_VENV),/tmp/rerun-venv)
viewer-shot: $(LCM_STAMP) $(REPLAY_DIR)/viewer_shot.mjs | $(DEPS_STAMP)
	@test -n "$$FFM_VS_LOG" || { echo "usage: make viewer-shot LOG=flight.lcmlog|flight.mcap [OUT=shot.png] [RERUN_VENV=dir]" >&2; exit 2; }
	$(PY) -m ffm.logtools.viewer_shot "$$FFM_VS_LOG" -o "$$FFM_VS_OUT" --report "$${FFM_VS_OUT%.png}.json" \
	  --rerun-venv "$$FFM_VS_VENV" --node-dir $(REPLAY_DIR)
