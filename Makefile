# Quick start: `make run` (set up, then fly the default scenario) and `make test` (set up, then test).
PYTHON ?= python3
VENV ?= .venv
BIN := $(VENV)/bin
SCENARIO ?= scenarios/quickstart.toml
# The numerics most unlike a modern x86-64 default (libm without AVX/FMA, numpy without its
# AVX2/AVX-512 kernels, torch's default kernels, one thread): the golden outputs must hold
# under them too (tests/golden_tool.py, MOST_DIFFERENT).
OTHER_NUMERICS := GLIBC_TUNABLES=glibc.cpu.hwcaps=-AVX2,-FMA,-AVX \
	NPY_DISABLE_CPU_FEATURES="X86_V3 X86_V4" ATEN_CPU_CAPABILITY=default OMP_NUM_THREADS=1

.PHONY: setup run test test-numerics docs lint bench clean

$(BIN)/uavsearch: pyproject.toml
	$(PYTHON) -m venv $(VENV)
	$(BIN)/pip install --upgrade pip
	$(BIN)/pip install -e '.[dev,ray,docs]'
	touch $@

setup: $(BIN)/uavsearch

run: setup
	$(BIN)/uavsearch run $(SCENARIO)

# In a random order (the seed is printed last), on every core.
test: setup
	$(BIN)/pytest -q -n auto --dist worksteal

# The golden outputs again, under other numerics (CI runs it after `make test`).
test-numerics: setup
	$(OTHER_NUMERICS) $(BIN)/pytest -q -n auto -p no:randomly tests/test_golden.py

# The documentation site into site/; strict: a broken link or reference fails.
docs: setup
	NO_MKDOCS_2_WARNING=1 $(BIN)/mkdocs build --strict

lint: setup
	$(BIN)/ruff check .
	$(BIN)/mypy

bench: setup
	for b in benchmarks/*.py; do $(BIN)/python $$b || exit 1; done

clean:
	rm -rf $(VENV) runs site .pytest_cache .mypy_cache .ruff_cache
