# One-command set-up and the two README commands. Every target is idempotent: make re-runs a step
# only when its inputs changed, so a second `make test` starts testing within seconds.
VENV    := .venv
PY      := $(VENV)/bin/python
PIP     := $(VENV)/bin/pip
PREFIX  := $(abspath $(VENV))
ROBOT   ?= cartpole
MODE    ?=           # empty: the robot's configured mode (config/<robot>.yaml, nmpc_node.mode)
DURATION ?= $(if $(filter diffdrive,$(ROBOT)),26,15)   # the diff-drive's figure-eight takes 20 s

# DDS on loopback only (config/dds/loopback.xml, see README "Security"); a FASTRTPS_DEFAULT_PROFILES_FILE of
# your own (empty: Fast DDS's builtin transports) wins. With the profile the discovery range must not be
# LOCALHOST (the rmw would add a transport on every interface).
export FASTRTPS_DEFAULT_PROFILES_FILE ?= $(abspath config/dds/loopback.xml)
export ROS_AUTOMATIC_DISCOVERY_RANGE := $(if $(FASTRTPS_DEFAULT_PROFILES_FILE),SYSTEM_DEFAULT,LOCALHOST)
export AMENT_PREFIX_PATH := $(PREFIX)
# The CLI and the nodes read the checkout's config/ (edits apply at once, no reinstall).
export NMPC_ROS_CONFIG := $(abspath config)

.PHONY: setup system-deps run test test-slow bench robot-table clean

setup: system-deps $(VENV)/.prepared

# Debian packages for MuJoCo's off-screen rendering (EGL with Mesa's software renderer; only `--video`
# and its test need them) and ccache (a JIT solver rebuilt with other options, e.g. a live iteration limit,
# links its cached objects in seconds instead of compiling): installed when missing if we are root, else
# named in a warning.
SYSTEM_DEPS := libegl1 libgl1-mesa-dri ccache
system-deps:
	@if ! ldconfig -p | grep -q 'libEGL.so.1' || ! ls /usr/lib/*/dri/swrast_dri.so > /dev/null 2>&1 || \
	    ! command -v ccache > /dev/null; then \
	  if [ "$$(id -u)" = 0 ]; then \
	    apt-get install -y -q $(SYSTEM_DEPS) > /dev/null 2>&1 || \
	      (apt-get update -q > /dev/null && apt-get install -y -q $(SYSTEM_DEPS) > /dev/null); \
	  else echo "warning: off-screen rendering and quick solver rebuilds need: sudo apt-get install -y $(SYSTEM_DEPS)"; fi; fi

$(VENV)/.deps: requirements.txt constraints.txt
	python3 -m venv $(VENV)
	$(PIP) install --quiet -r requirements.txt -c constraints.txt
	touch $@

$(VENV)/.interfaces: $(VENV)/.deps nmpc_interfaces/CMakeLists.txt nmpc_interfaces/package.xml $(wildcard nmpc_interfaces/srv/*.srv nmpc_interfaces/action/*.action)
	mkdir -p build
	CMAKE_PREFIX_PATH=$(PREFIX) cmake -S nmpc_interfaces -B build/nmpc_interfaces \
	    -DCMAKE_INSTALL_PREFIX=$(PREFIX) -DPython3_EXECUTABLE=$(PREFIX)/bin/python -DBUILD_TESTING=OFF > build/nmpc_interfaces.log 2>&1 \
	  || (cat build/nmpc_interfaces.log; exit 1)
	cmake --build build/nmpc_interfaces -j2 >> build/nmpc_interfaces.log 2>&1 || (cat build/nmpc_interfaces.log; exit 1)
	cmake --install build/nmpc_interfaces >> build/nmpc_interfaces.log 2>&1 || (cat build/nmpc_interfaces.log; exit 1)
	touch $@

# A regular (not editable) install, like colcon's: config and launch files in .venv/share/nmpc_ros, the
# console scripts in .venv/bin and, where `ros2 run` and `ros2 launch` look (<prefix>/lib/<package>, which a
# wheel install cannot target), as links to them: one per console script the installed package declares.
# Re-installed whenever a source file changes (about 8 s).
SOURCES := $(shell find nmpc_ros sim_node config launch -type f -not -path '*__pycache__*' 2>/dev/null)

$(VENV)/.package: $(VENV)/.interfaces setup.py setup.cfg package.xml resource/nmpc_ros $(SOURCES)
	rm -rf build/lib build/bdist.* nmpc_ros.egg-info
	$(PIP) install --quiet --no-deps --no-build-isolation .
	rm -rf build/lib build/bdist.* nmpc_ros.egg-info
	rm -rf $(VENV)/lib/nmpc_ros && mkdir -p $(VENV)/lib/nmpc_ros
	for exe in $$($(PY) -c "from importlib.metadata import distribution as d; \
	    print(*sorted(p.name for p in d('nmpc_ros').entry_points if p.group == 'console_scripts'))"); do \
	  test -x $(VENV)/bin/$$exe && ln -s ../../bin/$$exe $(VENV)/lib/nmpc_ros/$$exe || exit 1; done
	touch $@

# The default robot's controller uses JIT-compiled solvers: compile them now (about 30 s, cached under
# ~/.cache/nmpc_ros) rather than when the node starts.
$(VENV)/.prepared: $(VENV)/.package
	$(VENV)/bin/nmpc-ros prepare --robot cartpole
	touch $@

# The main job: simulator + planner + NMPC on the default robot, with a summary at the end.
run: setup
	$(VENV)/bin/nmpc-ros prepare --robot $(ROBOT)
	ROS_DOMAIN_ID=$${ROS_DOMAIN_ID:-17} $(VENV)/bin/nmpc-ros launch --robot $(ROBOT) $(if $(strip $(MODE)),--mode $(MODE)) --duration $(DURATION)

# `make test`: every test but the longest closed loops and pipelines (marked slow), 8-10 min on 2 cores;
# `make test-slow` runs those (~10 min); CI (.ci/run) runs both.
test: setup
	$(PY) -m pytest -q -m 'not slow' --durations=15 test

test-slow: setup
	$(PY) -m pytest -q -m slow --durations=5 test

bench: setup
	$(PIP) install --quiet -r bench/requirements.txt -c constraints.txt
	$(PY) bench/run_all.py

# The README's robot table from real runs (every robot's modes, and a mismatch with a push; ~10 min).
robot-table: setup
	for r in cartpole acrobot quadrotor; do $(VENV)/bin/nmpc-ros prepare --robot $$r || exit 1; done
	ROS_DOMAIN_ID=$${ROS_DOMAIN_ID:-18} $(PY) tools/robot_table.py

clean:
	rm -rf $(VENV) build install log
