# Everything runs inside the project's own virtual environment, made by `make install`.
VENV ?= .venv
PY := $(VENV)/bin/python
export NUMBA_CACHE_DIR ?= $(CURDIR)/.numba_cache

.PHONY: install demo test test-real test-fast bench bench-quick lint clean

$(PY):
	python3 -m venv $(VENV)

install: $(PY)
	$(PY) -m pip install --upgrade pip
	$(PY) -m pip install torch==2.13.0
	$(PY) -m pip install -e '.[dev]'

demo:
	$(PY) -m gesture.demo

# `make test`: unit tests and one smoke test per real program; `make test-real`: the wheel and the
# long runs of real programs (pyproject.toml `markers`). CI runs both.
test:
	$(PY) -m pytest -q -m "not real"

test-real:
	$(PY) -m pytest -q -m real

test-fast:
	$(PY) -m pytest -q -m "not slow and not real"

bench:
	$(PY) -m experiments.run_benchmarks $(BENCH_ARGS)

# Every benchmark once at reduced sizes (each module's QUICK), into outputs/bench_quick/RESULTS.md.
bench-quick:
	$(PY) -m experiments.run_benchmarks --quick $(BENCH_ARGS)

lint:
	$(PY) -m ruff check gesture tests experiments
	$(PY) -m ruff format --check gesture tests experiments

clean:
	rm -rf outputs multirun data_cache .pytest_cache .ruff_cache
