# The two commands: `make demo` and `make test`. Both create .venv when missing and
# (re)install the project when pyproject.toml, setup.py or the compiled core's sources are
# newer than the last install.
PYTHON ?= python3
CXX    ?= g++
VENV   := .venv
PY     := $(VENV)/bin/python
STAMP  := $(VENV)/.installed
CORE   := $(wildcard runtime/control/core/*.cpp runtime/control/core/*.hpp)
# what the compiled tick core is built with (setup.py); installed first so that the editable
# install can build without an isolated environment (which would download pin a second time)
BUILD_DEPS := "setuptools>=77" wheel "pybind11>=2.12" "cmeel-eigen>=3.4.1,<3.5" "pin>=3.0"

.PHONY: demo test bench clean compiler

$(PY):
	$(PYTHON) -m venv $(VENV)
	$(PY) -m pip install --quiet --upgrade pip

compiler:
	@command -v $(CXX) >/dev/null 2>&1 || { echo "make: no C++ compiler ($(CXX)) found: motorik's tick core is C++17."; \
	  echo "      install one, e.g. 'apt install g++' (Debian/Ubuntu) or 'dnf install gcc-c++' (Fedora), then run make again"; exit 1; }

$(STAMP): pyproject.toml setup.py $(CORE) | $(PY) compiler
	$(PY) -m pip install --quiet $(BUILD_DEPS)
	$(PY) -m pip install --quiet --no-build-isolation -e '.[test,live]'
	touch $(STAMP)

demo: $(STAMP)
	$(VENV)/bin/motorik demo

test: $(STAMP)
	$(PY) -m pytest -n 2 -q tests

bench: $(STAMP)
	$(PY) -m pip install --quiet -e '.[test,live,bench]' --no-build-isolation
	$(VENV)/bin/motorik bench

clean:
	rm -rf $(VENV) runs .pytest_cache build runtime/control/_core*.so
