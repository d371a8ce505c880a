# make install: .venv with the package and every pinned dependency (idempotent)
# make test:    install, then the whole test suite
# make demo:    install, then the main job
# make config:  regenerate config/<system>.yaml, the shipped URDFs and the Foxglove layouts
#               from the descriptors
PYTHON ?= python3
VENV := .venv
BIN := $(VENV)/bin
STAMP := $(VENV)/.installed
#: what ``python -m smc_control.loop.compiled`` imports: installed first, so that it can start
COMPILE_NEEDS := numpy|scipy|pyyaml|numba|llvmlite
#: what interfaces/build.py needs: the ROS wheels (generators, ament_cmake) and their tools
INTERFACE_NEEDS := ros-jazzy-|catkin-pkg==|empy==|lark-parser==
#: the package's own bytecode: an editable install writes none, and under
#: PYTHONDONTWRITEBYTECODE (set in many containers) Python caches none either, so every
#: process would compile the package's modules again (pip writes the wheels')
BYTECODE := $(BIN)/python -m compileall -q smc_control
#: Foxglove's bag readers, which only the tests that decode as Foxglove does use
NPM_CI := if command -v npm >/dev/null; then (cd test/js && npm ci --no-audit --no-fund \
	--loglevel=error); else echo 'npm not found: the tests that read bags with the Foxglove \
	readers need it (install Node.js with npm, then make install again)'; fi
export ROS_AUTOMATIC_DISCOVERY_RANGE := LOCALHOST

.PHONY: install test demo bench config clean

install: $(STAMP)

$(STAMP): requirements.txt setup.py setup.cfg package.xml smc_control/systems.py test/js/package-lock.json \
		$(wildcard smc_control/loop/compiled/*.py smc_control/models/*.py smc_control/models/*.cpp \
		smc_control/controllers/*.py interfaces/*.py interfaces/*.cmake interfaces/*/* \
		interfaces/*/*/*)
	test -x $(BIN)/python || $(PYTHON) -m venv $(VENV)
	$(BIN)/python -m pip install --quiet --upgrade pip
	$(BIN)/python -m pip install --quiet $$(grep -E '^($(COMPILE_NEEDS))==' requirements.txt)
	$(BIN)/python -m pip install --quiet --no-deps --editable .
	# numba's cache is filled while the rest installs (then the Pinocchio bridge is built)
	# the interface packages build once the ROS wheels are in, while pip installs the rest
	$(BIN)/python -m smc_control.loop.compiled & compiling=$$!; \
		$(BIN)/python -m pip install --quiet $$(grep -E '^($(INTERFACE_NEEDS))' requirements.txt) \
		&& { $(BIN)/python interfaces/build.py build/interfaces & building=$$!; } \
		&& $(BIN)/python -m pip install --quiet -r requirements.txt \
		&& wait $$building \
		&& $(BIN)/python -m smc_control.models.pinocchio_bridge \
		&& $(NPM_CI); installed=$$?; wait $$compiling && exit $$installed
	touch $(STAMP)

# three workers on two cores: most ROS tests wait on discovery, the clock or another process
test: install
	$(BYTECODE)
	$(BIN)/python -m pytest -q -n 3 --dist loadfile --durations=15 test

demo: install
	$(BYTECODE)
	$(BIN)/python -m smc_control.demo

config: install
	for s in $$($(BIN)/python -c 'from smc_control.systems import SYSTEMS; print(*SYSTEMS)'); do \
		$(BIN)/smc_control params --system $$s --out config/$$s.yaml --force || exit 1; done
	$(BIN)/python -c 'from smc_control.descriptions import DIRECTORY, generate; generate.write_shipped(DIRECTORY)'
	$(BIN)/python -c 'from smc_control.descriptions import foxglove; foxglove.write_shipped("foxglove")'

bench: install
	for b in bench/*.py; do $(BIN)/python $$b || exit 1; done

clean:
	rm -rf $(VENV) build install log runs
