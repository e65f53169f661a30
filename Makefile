# densesusp: `make test` and `make demo` create the environment themselves on a fresh machine.
PYTHON ?= python3
VENV ?= .venv
PY := $(VENV)/bin/python
STAMP := $(VENV)/.installed

.PHONY: test test-slow demo bench venv clean

venv: $(STAMP)

$(STAMP): pyproject.toml
	test -x $(PY) || $(PYTHON) -m venv $(VENV)
	$(PY) -m pip install --quiet --upgrade pip
	$(PY) -m pip install --quiet -e '.[test,lammps]'
	touch $(STAMP)

test: $(STAMP)
	$(PY) -m pytest -q

test-slow: $(STAMP)
	$(PY) -m pytest -q -m slow

demo: $(STAMP)
	$(VENV)/bin/densesusp run examples/quick.toml --out demo_out --plot
	$(VENV)/bin/densesusp analyze demo_out --out demo_out/analysis
	$(VENV)/bin/densesusp report demo_out

bench: $(STAMP)
	$(PY) bench/bench_native.py
	$(PY) bench/compare_engines.py --n 2048 --phi 0.54 --rate 10 --steps 1000
	$(PY) bench/bench_analysis.py
	$(PY) bench/bench_implicit.py

clean:
	rm -rf demo_out .pytest_cache
