# Quick start:  make demo   |   make test
SHELL := /bin/bash
ENV := source .ci/env.sh &&

.PHONY: setup demo test test-core bench bench-node clean

setup:            ## venv with the pinned ROS 2 Jazzy wheels, colcon build into install/
	bash .ci/setup.sh

demo: setup       ## run planner_node on the built-in scene, send a goal, print the Path
	$(ENV) python -m mpa_planner.ros.demo

test: setup       ## every test (core without ROS, node over DDS)
	$(ENV) MPA_REQUIRE_ROS=1 python -m pytest -q test

test-core:        ## the tests without ROS (core, application layer); numpy, scipy and pytest
	python3 -m pytest -q test/core test/app

bench: setup      ## benchmark figures (core, maps, node); installs the optional mealpy
	# mealpy pins numpy<=1.26, which would slow everything down; its MPA runs on numpy 2 as it is
	.venv/bin/python -m pip install -q pandas && .venv/bin/python -m pip install -q --no-deps mealpy opfunu
	$(ENV) python benchmarks/bench_core.py
	$(ENV) python benchmarks/bench_maps.py
	$(ENV) python benchmarks/bench_node.py

bench-node: setup
	$(ENV) python benchmarks/bench_node.py

clean:
	rm -rf build install log
