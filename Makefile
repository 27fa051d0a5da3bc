# fluidsurf: set-up, build, demo and tests on Debian 12.
#
#   make demo    install what is missing, build what is stale, run the default demo
#   make test    the same, then lint, the docs' links, the C++ (ctest) and Python (pytest) suites
#   make test-fast  the same, but pytest -m "not slow": the tests marked slow (more than about
#                2 s each: runs, demos, mpirun, convergence studies) are left out
#   make lint    flake8 and isort --check-only on the Python sources (settings in .flake8,
#                .isort.cfg), clang-format --dry-run on geometry_cpp's C++ (.clang-format)
#   make docs    the Markdown checker (tests/test_docs.py): the links, paths and tables of
#                README.md and docs/*.md resolve inside the repository
#
# Debian packages are installed with apt-get (as root, or through sudo). The project
# lives in a venv of /usr/bin/python3 that sees the Debian packages (.venv); pip builds
# the C++ module offline with CMake (setup.py). Every step is skipped when up to date.
# libopenblas0-pthread replaces the reference BLAS: MUMPS factorises 5x faster with it.

SHELL := /bin/bash
PYTHON_SYSTEM := /usr/bin/python3
VENV := .venv
PY := $(VENV)/bin/python
STAMPS := .stamps
CPP_BUILD := build/cpp
JOBS ?= $(shell nproc 2>/dev/null || echo 2)

APT_PACKAGES := python3-dolfinx python3-gmsh python3-meshio python3-h5py \
	python3-matplotlib python3-scipy python3-pytest python3-venv python3-pip \
	python3-setuptools python3-wheel python3-pybind11 pybind11-dev libeigen3-dev \
	libgtest-dev libcgal-dev cmake g++ make openmpi-bin git libopenblas0-pthread libmetis5 \
	python3-vtk9 python3-flake8 python3-isort clang-format

CPP_SOURCES := CMakeLists.txt $(shell find geometry_cpp -type f 2>/dev/null)
# What clang-format formats and `make lint` checks.
CPP_FORMATTED := $(shell find geometry_cpp -type f \( -name '*.h' -o -name '*.cpp' \) 2>/dev/null | sort)

# Sections of the test suite: run one with `make test PYTEST_ARGS="-k curvature"`.
PYTEST_ARGS ?=

.PHONY: demo test test-fast deps install lint docs cpp-test pytest bench clean

demo: install
	$(VENV)/bin/fluidsurf run demos/perturbed_sphere.toml --out runs/demo --overwrite --set surface.h=0.08 \
		--set time.t_end=1.0 --set output.every=10

test: install lint docs cpp-test pytest

# The tests marked slow (pyproject.toml's markers) left out; ctest takes seconds once built.
test-fast: install lint docs cpp-test
	$(PY) -m pytest -m "not slow" $(PYTEST_ARGS)

lint: deps
	$(PYTHON_SYSTEM) -m flake8
	$(PYTHON_SYSTEM) -m isort --check-only --diff .
	clang-format --dry-run --Werror $(CPP_FORMATTED)

# Needs only the system pytest: the checker reads Markdown, it imports nothing of fluidsurf.
docs: deps
	$(PYTHON_SYSTEM) -m pytest -q -p no:cacheprovider tests/test_docs.py

deps:
	@missing=$$(for p in $(APT_PACKAGES); do \
		dpkg-query -W -f='$${db:Status-Abbrev}' $$p 2>/dev/null | grep -q '^ii' || echo $$p; \
	done); \
	if [ -n "$$missing" ]; then \
		echo "fluidsurf: installing Debian packages:" $$missing; \
		if [ "$$(id -u)" = 0 ]; then SUDO=; else SUDO=sudo; fi; \
		$$SUDO apt-get update -q && \
		DEBIAN_FRONTEND=noninteractive $$SUDO apt-get install -y -q --no-install-recommends $$missing; \
	fi

$(PY): | deps
	$(PYTHON_SYSTEM) -m venv --system-site-packages $(VENV)

$(STAMPS)/install: $(PY) pyproject.toml setup.py $(CPP_SOURCES) | deps
	$(PY) -m pip install --quiet --no-build-isolation --no-deps --no-index -e .
	@mkdir -p $(STAMPS) && touch $@

install: deps $(STAMPS)/install

$(CPP_BUILD)/CMakeCache.txt: CMakeLists.txt geometry_cpp/CMakeLists.txt | deps
	cmake -S . -B $(CPP_BUILD) -DCMAKE_BUILD_TYPE=Release -DFLUIDSURF_BUILD_TESTS=ON \
		-DFLUIDSURF_BUILD_MODULE=OFF

cpp-test: $(CPP_BUILD)/CMakeCache.txt
	cmake --build $(CPP_BUILD) -j $(JOBS)
	cd $(CPP_BUILD) && ctest --output-on-failure

pytest: install
	$(PY) -m pytest $(PYTEST_ARGS)

bench: install
	$(PY) bench/geometry_update.py

clean:
	rm -rf build $(STAMPS) fluidsurf/_geometry*.so *.egg-info
