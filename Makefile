# The two commands: `make run` (the main job) and `make test` (the whole suite). Each sets itself up:
# .venv with pinned ROS 2 Jazzy wheels and tools, msg_defs/ built into the venv's ament prefix, this
# project installed. Stamps make a second run with nothing changed take seconds.

SHELL := /bin/bash
PYTHON ?= $(shell command -v python3.11 || command -v python3)
VENV := $(CURDIR)/.venv
PY := $(VENV)/bin/python
STAMPS := .stamps
MSG_SOURCES := $(shell find msg_defs -type f -not -name '*.md')
# A real (not editable) install: ros2 run, the tests and the user all run the same installed copy, and
# pip's editable mode would not install the ament index files and lib/<pkg>/ executables (data_files).
PROJECT_SOURCES := setup.py $(shell find pi2_ros pi2_sim tools/ros2_run tools/prefix -not -type d -not -name '*.pyc' 2>/dev/null)
# Keep ROS traffic on this machine (see docs/setup.md).
export ROS_AUTOMATIC_DISCOVERY_RANGE := LOCALHOST
export AMENT_PREFIX_PATH := $(VENV)

.PHONY: setup run test lint bench clean

setup: $(STAMPS)/project

$(PY):
	@$(PYTHON) -c 'import sys; sys.exit(sys.version_info[:2] != (3, 11) and "need Python 3.11 (pybullet and the ROS wheels are cp311): set PYTHON=")'
	$(PYTHON) -m venv $(VENV)

$(STAMPS)/deps: requirements/base.txt requirements/constraints.txt | $(PY)
	$(PY) -m pip install --quiet --disable-pip-version-check -r requirements/base.txt -c requirements/constraints.txt
	$(PY) tools/patch_cmake_exports.py $(VENV)
	@mkdir -p $(STAMPS) && touch $@

$(STAMPS)/msgs: $(STAMPS)/deps $(MSG_SOURCES)
	@mkdir -p build
	cmake -S msg_defs -B build/msg_defs -DCMAKE_PREFIX_PATH=$(VENV) -DCMAKE_INSTALL_PREFIX=$(VENV) \
	  -DPython3_EXECUTABLE=$(PY) -DBUILD_TESTING=OFF -DCMAKE_BUILD_TYPE=Release > build/msg_defs.log 2>&1 \
	  || (cat build/msg_defs.log; exit 1)
	cmake --build build/msg_defs -j 2 >> build/msg_defs.log 2>&1 || (tail -50 build/msg_defs.log; exit 1)
	cmake --install build/msg_defs >> build/msg_defs.log 2>&1 || (tail -50 build/msg_defs.log; exit 1)
	@touch $@

$(STAMPS)/project: $(STAMPS)/msgs $(PROJECT_SOURCES)
	@# setuptools builds in build/lib and keeps what is there: a module deleted or moved in the source would
	@# still be installed from an earlier build
	rm -rf build/lib build/bdist.*
	$(PY) -m pip install --quiet --disable-pip-version-check --no-deps --no-build-isolation --force-reinstall .
	@touch $@

run: setup
	$(VENV)/bin/pi2 train --task viapoint --dofs 10 --executors 2 --updates 50 --bag bags/viapoint10-$$(date +%Y%m%d-%H%M%S)

test: setup
	$(VENV)/bin/ruff check .
	$(VENV)/bin/pytest

lint: setup
	$(VENV)/bin/ruff check .

clean:
	rm -rf $(STAMPS) build
