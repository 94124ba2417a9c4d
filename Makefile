# The two commands a user needs on a fresh machine: `make demo` and `make test`.
# Every target sets up .venv first when it is missing.
PYTHON ?= python3
VENV := .venv
BIN := $(VENV)/bin
STAMP := $(VENV)/.installed

.PHONY: setup test bench demo lint clean

setup: $(STAMP)

$(STAMP): pyproject.toml
	test -x $(BIN)/python || $(PYTHON) -m venv $(VENV)
	$(BIN)/python -m pip install --upgrade pip
	# torch first, pinned: 2.13.0 is the CPU build on this disk; anything looser pulls CUDA.
	$(BIN)/python -m pip install torch==2.13.0
	$(BIN)/python -m pip install -e '.[dev,ray]'
	touch $(STAMP)

test: $(STAMP)
	$(BIN)/ruff check .
	# One test process per core (pytest-xdist); a test file stays on one worker, so its
	# module fixtures are built once.
	$(BIN)/python -m pytest -q -n auto --dist loadfile

bench: $(STAMP)
	$(BIN)/python -m benchmarks

demo: $(STAMP)
	$(BIN)/radarbrake demo --out demo_out

lint: $(STAMP)
	$(BIN)/ruff check .

clean:
	rm -rf $(VENV) demo_out bench_out benchmark_out baseline_out .pytest_cache .hypothesis
