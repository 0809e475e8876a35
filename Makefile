# Every target creates or refreshes .venv by itself.
PYTHON ?= python3
VENV   := .venv
PY     := $(VENV)/bin/python
STAMP  := $(VENV)/.installed-stamp

.PHONY: setup test flight bench clean

$(STAMP): pyproject.toml
	test -x $(PY) || $(PYTHON) -m venv $(VENV)
	$(PY) -m pip install --quiet --upgrade pip
	$(PY) -m pip install --quiet -e '.[test]'
	touch $(STAMP)

setup: $(STAMP)

test: $(STAMP)
	$(PY) -m pytest -q

flight: $(STAMP)
	$(VENV)/bin/lpv-synth

bench: $(STAMP)
	$(PY) benchmarks/synthesis.py

clean:
	rm -rf $(VENV) .pytest_cache
