# make install: .venv with the package and every pinned dependency (idempotent)
# make test:    install, then the whole test suite
# make demo:    install, then the main job
# make config:  regenerate config/<system>.yaml, the shipped URDFs and the Foxglove layouts
#               from the descriptors
PYTHON ?= python3
VENV := .venv
BIN := $(VENV)/bin
STAMP := $(VENV)/.installed
#: uv installs the pinned wheels in seconds where pip takes half a minute; pip installs them
#: wherever uv cannot (its own index unreachable, a failed download).  Both write the
#: wheels' bytecode: under PYTHONDONTWRITEBYTECODE (set in many containers) Python never
#: caches it, and every process would compile numpy, rclpy and matplotlib again
UV := $(BIN)/python -m uv pip install --quiet --compile-bytecode --python $(BIN)/python
PIP := $(BIN)/python -m pip install --quiet
#: this package's own bytecode, for the same reason: an editable install writes none
BYTECODE := $(BIN)/python -m compileall -q smc_control
export ROS_AUTOMATIC_DISCOVERY_RANGE := LOCALHOST

.PHONY: install test demo bench config clean

install: $(STAMP)

$(STAMP): requirements.txt setup.py setup.cfg package.xml smc_control/systems.py test/js/package-lock.json \
		$(wildcard smc_control/loop/compiled/*.py smc_control/models/*.py smc_control/controllers/*.py)
	test -x $(BIN)/python || $(PYTHON) -m venv $(VENV)
	$(PIP) $$(grep -E '^uv==' requirements.txt) || echo 'uv not installed: pip installs instead'
	$(UV) -r requirements.txt || $(PIP) -r requirements.txt
	$(UV) --no-deps --editable . || $(PIP) --no-deps --editable .
	# numba's cache is filled while npm installs Foxglove's readers (for the tests)
	$(BIN)/python -m smc_control.loop.compiled & compiling=$$!; \
		(cd test/js && npm ci --no-audit --no-fund --loglevel=error); \
		installed=$$?; wait $$compiling && exit $$installed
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
