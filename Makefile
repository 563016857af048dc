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
BUILD_DEPS := "setuptools>=77" wheel build "pybind11>=2.12" "cmeel-eigen>=3.4.1,<3.5" "pin>=3.0"

# the wheel a user installs, built from the checkout (in-tree build/, so the core's objects are
# reused between builds); its module list is checked against the tree by tests/test_packaging.py
WHEEL_DIR := build/dist
WHEEL_STAMP := $(WHEEL_DIR)/.built
SOURCES := $(shell find errors primitives robots learners tasks runtime skills -name '*.py' -o -name '*.yaml' -o -name '*.md' -o -name '*.urdf' -o -name '*.json5' 2>/dev/null)
# the second numeric path: OpenBLAS's Haswell kernels and numpy without its AVX-512 dispatch,
# what an AVX2-only x86-64 machine runs; the numerics tests run again under it
KERNEL2 := OPENBLAS_CORETYPE=Haswell NPY_DISABLE_CPU_FEATURES="X86_V4 AVX512_ICL AVX512_SPR"
NUMERICS := tests/test_gauss.py tests/test_core_gauss.py tests/test_core_tick.py tests/test_constraints.py \
	tests/test_limits.py tests/test_nullspace.py tests/test_orientation.py tests/test_primitives_discrete.py \
	tests/test_primitives_rhythmic.py tests/test_primitives_forcing_noise.py tests/test_learners_theory.py \
	tests/test_learners_estimators.py tests/test_learners_algorithms.py tests/test_robots.py tests/test_runtime.py \
	tests/test_tick_runs.py tests/test_resim_config.py tests/test_skill_learning.py lab/tests/test_learners_studies.py

# the ROS 2 side of tests/test_ros2_zenoh_compat.py: older eclipse-zenoh releases, each in a venv of its
# own (only the binding; made once). Every current rmw_zenoh bundles zenoh-c 1.8.0, whose Python
# binding has no binary wheel on the index (an sdist needing Rust): the releases on either side of it
ROS2_ZENOH := 1.7.2 1.9.0
ROS2_ZENOH_VENVS := $(foreach v,$(ROS2_ZENOH),.venv-zenoh/$(v)/.installed)

.PHONY: demo test test-numerics install-check bench clean compiler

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

.venv-zenoh/%/.installed:
	rm -rf .venv-zenoh/$*
	$(PYTHON) -m venv .venv-zenoh/$*
	.venv-zenoh/$*/bin/python -m pip install --quiet --only-binary :all: eclipse-zenoh==$*
	touch $@

demo: $(STAMP)
	$(VENV)/bin/motorik demo

$(WHEEL_STAMP): $(STAMP) $(SOURCES) $(CORE) setup.py pyproject.toml MANIFEST.in
	rm -rf $(WHEEL_DIR) && mkdir -p $(WHEEL_DIR)
	# build/lib keeps the compiled core between builds, but no stale copy of a moved or deleted file
	find build -path 'build/lib.*/motorik/*' -type f ! -name '*.so' -delete 2>/dev/null || true
	$(PY) -m pip wheel --quiet --no-deps --no-build-isolation -w $(WHEEL_DIR) . 2>&1 | grep -v '^WARNING: Location' || true
	ls $(WHEEL_DIR)/motorik-*.whl >/dev/null && touch $(WHEEL_STAMP)

# the wheel in a fresh venv, used from outside the checkout (tools/install_check.sh)
install-check: $(WHEEL_STAMP)
	bash tools/install_check.sh $(WHEEL_DIR)/motorik-*.whl $(PYTHON)

# the numerics tests on the second kernel (KERNEL2): a tolerance that holds on one CPU path only fails here
test-numerics: $(STAMP)
	$(KERNEL2) $(PY) -m pytest -n 2 -q -p no:cacheprovider $(NUMERICS)

test: $(STAMP) install-check $(ROS2_ZENOH_VENVS)
	MOTORIK_WHEEL_DIR=$(WHEEL_DIR) MOTORIK_ROS2_ZENOH="$(ROS2_ZENOH)" $(PY) -m pytest -n 2 -q tests lab/tests
	$(MAKE) --no-print-directory test-numerics

bench: $(STAMP)
	$(PY) -m pip install --quiet -e '.[test,live,bench]' --no-build-isolation
	$(VENV)/bin/motorik bench

clean:
	rm -rf $(VENV) .venv-zenoh runs .pytest_cache build dist runtime/control/_core*.so
