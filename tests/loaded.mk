# make test-loaded: the suite on a busy machine (issue 13: tests assert behaviour, not scheduling luck).
# Starts one CPU hog per core (HOGS, default nproc: `sh -c 'while :; do :; done'`), killed at the end whatever
# happens (exit, failure, Ctrl-C), then runs, under them: a lockstep flight whose log must have no sequence gap
# in states or commands (tests/e2e/test_flight_loop.py::test_lockstep_log_has_no_sequence_gap_in_states_or_commands),
# then each of LOADED_TARGETS (default: every target of `make test`, in its order), one after the other, timed.
# Prints a table of the wall time of each and the total; the budget is 20 minutes on 2 busy cores.
HOGS ?= $(shell nproc)
LOADED_TARGETS ?= $(TESTS)

.PHONY: test-loaded
test-loaded: $(BIN)/ffsim-node $(BIN)/ffm-flight $(BIN)/tests/inproc_rollout $(LCM_STAMP) | $(DEPS_STAMP)
	@pids=""; trap 'kill $$pids 2>/dev/null; wait $$pids 2>/dev/null' EXIT INT TERM HUP; \
	for i in $$(seq $(HOGS)); do sh -c 'while :; do :; done' & pids="$$pids $$!"; done; \
	echo "make test-loaded: $(HOGS) CPU hogs running (pids$$pids)"; start=$$(date +%s); rc=0; \
	table="| target | wall s | load average at its end |"; \
	s=$$(date +%s); FFM_BIN=$(CURDIR)/$(BIN) tools/netns_run.sh $(PY) -m pytest -q tests/e2e/test_flight_loop.py \
	  -k no_sequence_gap || rc=$$?; \
	table="$$table\n| lockstep flight, no sequence gap | $$(( $$(date +%s) - s )) | $$(cut -d' ' -f1-3 /proc/loadavg) |"; \
	if [ $$rc -eq 0 ]; then for t in $(LOADED_TARGETS); do \
	  s=$$(date +%s); $(MAKE) --no-print-directory $$t || { rc=$$?; table="$$table\n| $$t (FAILED) | $$(( $$(date +%s) - s )) | |"; break; }; \
	  table="$$table\n| $$t | $$(( $$(date +%s) - s )) | $$(cut -d' ' -f1-3 /proc/loadavg) |"; done; fi; \
	printf "make test-loaded: under $(HOGS) CPU hogs\n$$table\n"; \
	echo "make test-loaded: exit $$rc after $$(( $$(date +%s) - start )) s under $(HOGS) CPU hogs (budget 1200 s)"; exit $$rc
