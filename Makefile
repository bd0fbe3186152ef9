# rcmac: `make train` and `make test` set everything up on a fresh clone.
PYTHON ?= python3
VENV   ?= .venv
PY     := $(VENV)/bin/python
STAMP  := $(VENV)/.installed

.PHONY: install train demo test test-slow lint bench clean

install: $(STAMP)

# Re-running is a no-op until pyproject.toml changes.
$(STAMP): pyproject.toml
	@test -x $(PY) || $(PYTHON) -m venv $(VENV)
	$(PY) -m pip install --quiet --upgrade pip
	$(PY) -m pip install --quiet -e '.[dev]'
	@touch $(STAMP)

# RCMAC on both sides in scenario A (about 12 min of training), then 500 test episodes.
train: install
	$(VENV)/bin/rcmac-train +preset=make_train

demo: install
	$(VENV)/bin/rcmac-demo

test: install
	$(PY) -m pytest -q -n 2

test-slow: install
	$(PY) -m pytest -q -m slow

lint: install
	$(VENV)/bin/ruff check .

bench: install
	$(PY) bench/env_bench.py
	$(PY) bench/update_bench.py
	$(PY) bench/differential_game.py

clean:
	rm -rf $(VENV) .pytest_cache .ruff_cache
