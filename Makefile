# Two commands: `make run` (set-up + main job) and `make test` (set-up + tests).
# Set-up is idempotent: a .venv in the repo, the package with its extras, and Debian's
# libosmesa6 for offscreen rendering and a C compiler (gcc) where they are missing and apt-get
# is available.
PYTHON ?= python3
VENV := .venv
PY := $(VENV)/bin/python
STAMP := $(VENV)/.installed-dev
PEERS := $(VENV)/.installed-peers
GLSTAMP := $(VENV)/.gl-checked
CCSTAMP := $(VENV)/.cc-checked

.PHONY: setup run test bench lint models clean claims

setup: $(STAMP) $(GLSTAMP) $(CCSTAMP)

$(STAMP): pyproject.toml
	@test -x $(PY) || $(PYTHON) -m venv $(VENV)
	@$(PY) -m pip install -q --disable-pip-version-check --upgrade pip
	@$(PY) -m pip install -q --disable-pip-version-check -e '.[dev]'
	@touch $@

$(GLSTAMP):
	@bash scripts/ensure_gl.sh
	@touch $@

$(CCSTAMP):
	@bash scripts/ensure_cc.sh
	@touch $@

run: setup
	@$(PY) -m heli_twin.run all

test: setup
	@$(PY) -m ruff check .
	@$(PY) -m pytest -q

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
