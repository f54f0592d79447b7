# export/: checkpoint -> C header (and ONNX). `make export CKPT=path.pt OUT=path.h [ONNX=path.onnx]`.
# Included by the top-level Makefile; uses RT_PYLIB (runtime/runtime.mk) for the runtime's layout.

.PHONY: export test-export
TESTS += test-export

export: $(RT_PYLIB) | $(DEPS_STAMP)
	@[ -n "$(CKPT)" ] && [ -n "$(OUT)" ] || { echo "usage: make export CKPT=checkpoint.pt OUT=policy.h [ONNX=actor.onnx]"; exit 2; }
	$(PY) -m ffm.export.ffm_export "$(CKPT)" -o "$(OUT)" --obs-lib $(RT_PYLIB) $(if $(ONNX),--onnx "$(ONNX)")

test-export: $(RT_PYLIB) | $(DEPS_STAMP)
	$(RT_PYENV) $(PY) -m pytest -q $(PYTEST_PAR) tests/export
