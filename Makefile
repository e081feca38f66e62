# progetto_esame: the two commands a user needs, and the pieces they are made of.
#   make run    set up, build, run the whole mission headless and print its summary
#   make test   set up, build, run every test (pytest unit tests, then the rostests)
# Both install what is missing (Debian packages, pybullet) and are safe to repeat.
SHELL := /bin/bash
export PATH := /usr/bin:/bin:$(PATH)
ROOT := $(CURDIR)
WS := $(ROOT)/.ws
ENV := source $(ROOT)/scripts/env.sh

# make rostest T=sim         runs test/rostest/sim.test only
# ROSTEST_JOBS=1 make test   the rostests one at a time (default: one per core)
# make unit PYTEST_ARGS=-k world
T ?=
PYTEST_ARGS ?=
ARGS ?=

.PHONY: run test setup build unit rostest bench clean

setup:
	@$(ROOT)/scripts/setup.sh

build: setup
	@$(ROOT)/scripts/build.sh

run: build
	@$(ENV) && $(ROOT)/scripts/run_mission.sh $(ARGS)

test: build
	@$(ENV) && $(ROOT)/scripts/run_tests.sh all

unit: build
	@$(ENV) && $(ROOT)/scripts/run_tests.sh unit $(PYTEST_ARGS)

rostest: build
	@$(ENV) && $(ROOT)/scripts/run_tests.sh rostest $(T)

bench: build
	@$(ENV) && for b in $(ROOT)/bench/bench_*.py; do echo "== $$b"; /usr/bin/python3 $$b || exit 1; done

clean:
	rm -rf $(WS)
