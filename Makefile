# The two commands: `make demo` and `make test`. Both create .venv when missing and
# (re)install the project when pyproject.toml is newer than the last install.
PYTHON ?= python3
VENV   := .venv
PY     := $(VENV)/bin/python
STAMP  := $(VENV)/.installed

.PHONY: demo test bench clean

$(PY):
	$(PYTHON) -m venv $(VENV)
	$(PY) -m pip install --quiet --upgrade pip

$(STAMP): pyproject.toml | $(PY)
	$(PY) -m pip install --quiet -e '.[test,live]'
	touch $(STAMP)

demo: $(STAMP)
	$(VENV)/bin/motorik demo

test: $(STAMP)
	$(PY) -m pytest -n 2 -q tests

bench: $(STAMP)
	$(PY) -m pip install --quiet -e '.[test,live,bench]'
	$(VENV)/bin/motorik bench

clean:
	rm -rf $(VENV) runs .pytest_cache
