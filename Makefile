# Set-up and every job of the project. `make run` and `make test` create .venv themselves.
PYTHON ?= python3
VENV := .venv
BIN := $(VENV)/bin
STAMP := $(VENV)/.installed
TEST_STAMP := $(VENV)/.installed-test

.PHONY: run test check-limits reproduce bench bench-swarms swarms sweep-data sweep-speed sweep-savings sweeps clean

# What running needs: the package and its dependencies, (re)installed when the package metadata changes.
$(STAMP): pyproject.toml
	$(PYTHON) -m venv $(VENV)
	$(BIN)/python -m pip install --quiet --upgrade pip
	$(BIN)/python -m pip install --quiet -e .
	touch $(STAMP)

# What testing adds (pytest, pytest-xdist, filelock, hypothesis, dask, xarray, h5netcdf, pandas, jsonschema): after a
# runtime (re)install, so `make run` then `make test` adds the extras and `make test` then `make run` installs nothing.
$(TEST_STAMP): $(STAMP)
	$(BIN)/python -m pip install --quiet -e '.[test]'
	touch $(TEST_STAMP)

## run: install what running needs, solve the paper's single-node case, write results/paper-single-node/
run: $(STAMP)
	$(BIN)/aerocomm solve scenarios/paper_single_node.yaml

## test: install the test extra, check the paper's feasibility limits, then run the whole test suite
# on every core (pytest-xdist); --durations shows the slowest tests. Work stealing balances the
# few long tests against the many short ones; a module's fixtures are set up again only in a
# process that stole some of its tests.
test: $(TEST_STAMP) check-limits
	MPLBACKEND=Agg $(BIN)/python -m pytest -q -n auto --dist worksteal --durations=25

## check-limits: recompute the paper's 78 MB / 56 MB / 120 kJ limits; fail outside tolerance
check-limits: $(STAMP)
	$(BIN)/python tests/check_limits.py

## reproduce: solve the paper's Section V, write results/reproduction.md and results/figures/
reproduce: $(STAMP)
	MPLBACKEND=Agg $(BIN)/aerocomm reproduce --output results

## bench: install the bench extra (CVXPY + Clarabel), time every method against a plain Opti baseline and that peer
bench: $(STAMP)
	$(BIN)/python -m pip install --quiet -e '.[bench]'
	MPLBACKEND=Agg $(BIN)/python tests/bench.py
	MPLBACKEND=Agg $(BIN)/python tests/bench_simulation.py
	$(BIN)/python tests/bench_swarms.py --quick

## bench-swarms: time the structured methods against N (network with relaying, mac), and the largest network in 10 min
bench-swarms: $(STAMP)
	$(BIN)/python tests/bench_swarms.py

## swarms: regenerate scenarios/swarm_16_relaying.yaml, swarm_32_relaying.yaml and mac_64.yaml
swarms: $(STAMP)
	$(BIN)/python -m aerocomm_cli.scenario.swarms scenarios

## sweep-data: energy vs data load, free speed vs fixed 65 km/h, up to the capacity
sweep-data: $(STAMP)
	MPLBACKEND=Agg $(BIN)/aerocomm sweep scenarios/sweeps/data_load.yaml --output results

## sweep-speed: energy vs maximum speed, for three data loads
sweep-speed: $(STAMP)
	MPLBACKEND=Agg $(BIN)/aerocomm sweep scenarios/sweeps/max_speed.yaml --output results

## sweep-savings: what the optimum saves against today's policies (aerocomm compare) vs data load
sweep-savings: $(STAMP)
	MPLBACKEND=Agg $(BIN)/aerocomm sweep scenarios/sweeps/savings.yaml --output results

sweeps: sweep-data sweep-speed sweep-savings

clean:
	rm -rf $(VENV) .pytest_cache .hypothesis build *.egg-info
	# generated results; the curated ones (README, reproduction report and figures) are tracked
	git clean -fdX results 2>/dev/null || true
