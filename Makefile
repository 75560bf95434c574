# Two commands: `make run` (set-up + main job) and `make test` (set-up + tests).
# Set-up is idempotent: a .venv in the repo, the package with its extras, and Debian's
# libosmesa6 for offscreen rendering, a C compiler (gcc), and Chromium with its driver for the
# page tests, where they are missing and apt-get is available.
PYTHON ?= python3
VENV := .venv
PY := $(VENV)/bin/python
STAMP := $(VENV)/.installed-dev
PEERS := $(VENV)/.installed-peers
GLSTAMP := $(VENV)/.gl-checked
CCSTAMP := $(VENV)/.cc-checked
BROWSERSTAMP := $(VENV)/.browser-checked

.PHONY: setup run test test-portable bench lint models clean claims

setup: $(STAMP) $(GLSTAMP) $(CCSTAMP) $(BROWSERSTAMP)

# LOCK=requirements/ci.txt (what .ci/run passes): the exact versions the suite was last green with
LOCK ?=
$(STAMP): pyproject.toml $(LOCK)
	@test -x $(PY) || $(PYTHON) -m venv $(VENV)
	@$(PY) -m pip install -q --disable-pip-version-check --upgrade pip
	@if [ -n "$(LOCK)" ]; then $(PY) -m pip install -q --disable-pip-version-check -r $(LOCK); fi
	@$(PY) -m pip install -q --disable-pip-version-check -e '.[dev]'
	@touch $@

$(GLSTAMP):
	@bash scripts/ensure_gl.sh
	@touch $@

$(CCSTAMP):
	@bash scripts/ensure_cc.sh
	@touch $@

# only once found: a machine without the browser tries again at the next set-up
$(BROWSERSTAMP):
	@bash scripts/ensure_browser.sh
	@command -v chromium >/dev/null 2>&1 && command -v chromedriver >/dev/null 2>&1 && touch $@ || true

run: setup
	@$(PY) -m heli_twin.run all

# the suite on TEST_WORKERS processes (pytest-xdist), a test file to a process: its module fixtures
# are built once; the files go out in tests/conftest.py's order (the longest first);
# TEST_WORKERS=0 runs it in this process
TEST_WORKERS ?= 2
test: setup
	@$(PY) -m ruff check .
	@$(PY) -m mypy
	@$(PY) -m pytest -q -n $(TEST_WORKERS) --dist loadfile --no-loadscope-reorder

# the mpQP and numerics tests again on other arithmetic paths of this machine: an AVX2 machine
# without AVX-512 (numpy's X86_V4 kernels off, OpenBLAS's Haswell kernels, numba for haswell),
# then a generic x86-64 (no AVX at all in numpy and numba, OpenBLAS's Nehalem kernels); each with
# numba caches of its own
PORTABLE_TESTS ?= tests/controllers
AVX2_ENV := NPY_DISABLE_CPU_FEATURES="X86_V4 AVX512_ICL AVX512_SPR" OPENBLAS_CORETYPE=Haswell \
	NUMBA_CPU_NAME=haswell NUMBA_CACHE_DIR=$(VENV)/numba-haswell
GENERIC_ENV := NPY_DISABLE_CPU_FEATURES="X86_V3 X86_V4 AVX512_ICL AVX512_SPR" OPENBLAS_CORETYPE=Nehalem \
	NUMBA_CPU_NAME=generic NUMBA_CACHE_DIR=$(VENV)/numba-generic
test-portable: setup
	@echo "== AVX2 path" && $(AVX2_ENV) $(PY) scripts/arith_path.py && $(AVX2_ENV) $(PY) -m pytest -q $(PORTABLE_TESTS)
	@echo "== generic x86-64 path" && $(GENERIC_ENV) $(PY) scripts/arith_path.py && \
		$(GENERIC_ENV) $(PY) -m pytest -q $(PORTABLE_TESTS)

# the README's claims table: `all` on both profiles (the paper's from `make run`), then the table
claims: setup
	@test -f renders/metrics.json || $(PY) -m heli_twin.run all --no-video
	@$(PY) -m heli_twin.run all --profile lab --no-video --out renders/lab
	@$(PY) -m heli_twin.claims renders/metrics.json renders/lab/metrics.json --readme README.md

$(PEERS): $(STAMP)
	@$(PY) -m pip install -q --disable-pip-version-check -e '.[dev,peers]'
	@touch $@

# make bench                      every subject (about 19 minutes on 2 cores)
# make bench BENCH="mpqp online"  only these (names: python -m benchmarks --help)
bench: setup $(PEERS)
	@$(PY) -m benchmarks $(BENCH)

lint: setup
	@$(PY) -m ruff check .

clean:
	rm -rf $(VENV) build renders/*.mp4 renders/*.gif renders/*.png renders/*.json .pytest_cache
