# Every target works from a fresh clone: it creates .venv and installs the
# package (editable, with the dev extras) when pyproject.toml changes.
PYTHON ?= python3
VENV   := .venv
PY     := $(VENV)/bin/python
STAMP  := $(VENV)/.installed
DEST   ?= out/embedded

.PHONY: all derive test lint sim c-export c-check bench robustness fuzz clean

all: test

$(STAMP): pyproject.toml
	test -x $(PY) || $(PYTHON) -m venv $(VENV)
	$(PY) -m pip install --quiet --upgrade pip
	$(PY) -m pip install --quiet -e '.[dev]'
	touch $(STAMP)

derive: $(STAMP)
	$(PY) -m derive --out generated

test: $(STAMP)
	$(PY) -m pytest -q

lint: $(STAMP)
	$(PY) -m ruff check derive runtime tests bench

sim: $(STAMP)
	$(PY) -m runtime.sim paper --out out/paper

c-export: $(STAMP)
	$(PY) -m runtime.export --dest $(DEST)

c-check: c-export
	$(MAKE) -C $(DEST) check

bench: $(STAMP)
	$(PY) -m bench --out out/bench

robustness: $(STAMP)
	$(PY) -m runtime.robustness --out out/robustness

clean:
	rm -rf out build .nhtrack-cache .pytest_cache
