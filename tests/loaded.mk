# make test-loaded: the suite on a busy machine (issue 13: tests assert behaviour, not scheduling luck).
# Starts one CPU hog per core (HOGS, default nproc: `sh -c 'while :; do :; done'`), killed at the end whatever
# happens (exit, failure, Ctrl-C), then runs, under them: a lockstep flight whose log must have no sequence gap
# in states or commands (tests/e2e/test_flight_loop.py::test_lockstep_log_has_no_sequence_gap_in_states_or_commands),
# then LOADED_TARGETS (default: `make test`). Prints the wall time; the budget is 20 minutes on 2 busy cores.
HOGS ?= $(shell nproc)
LOADED_TARGETS ?= test

.PHONY: test-loaded
test-loaded: $(BIN)/ffsim-node $(BIN)/ffm-flight $(BIN)/tests/inproc_rollout $(LCM_STAMP) | $(DEPS_STAMP)
	@pids=""; trap 'kill $$pids 2>/dev/null; wait $$pids 2>/dev/null' EXIT INT TERM HUP; \
	for i in $$(seq $(HOGS)); do sh -c 'while :; do :; done' & pids="$$pids $$!"; done; \
	echo "make test-loaded: $(HOGS) CPU hogs running (pids$$pids)"; start=$$(date +%s); \
	FFM_BIN=$(CURDIR)/$(BIN) tools/netns_run.sh $(PY) -m pytest -q tests/e2e/test_flight_loop.py \
	  -k no_sequence_gap && $(MAKE) --no-print-directory $(LOADED_TARGETS); rc=$$?; \
	echo "make test-loaded: exit $$rc after $$(( $$(date +%s) - start )) s under $(HOGS) CPU hogs"; exit $$rc
