# colontwin: `make demo` runs the default scene, `make test` runs the test suite; both set themselves up first.
PY := .venv/bin/python
OUT ?= out/healthy

.PHONY: setup demo test fmus bench clean

setup:
	@bash tools/bootstrap.sh

demo: setup
	@$(PY) -m colontwin.cli run healthy --out $(OUT)

test: setup
	@$(PY) -m pytest -q $(PYTEST_ARGS)

fmus: setup
	@$(PY) build_fmus.py --preset quick

bench: setup
	@$(PY) benchmarks/run_all.py

clean:
	rm -rf out fmus/*.fmu fmus/*.ssp
