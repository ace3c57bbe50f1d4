# Two commands on a fresh machine: `make demo` (the main job) and `make test`.
# Every target creates / updates .venv itself; re-running is cheap (a stamp file tracks the pins).
PYTHON ?= python3
VENV := .venv
BIN := $(VENV)/bin
STAMP := $(VENV)/.installed
DEV_STAMP := $(VENV)/.installed-dev
PROFILE := $(CURDIR)/vtt_ros/resources/fastdds_shm_only.xml
# DDS stays on this machine in everything make runs (a user's own profile is respected outside tests).
export FASTRTPS_DEFAULT_PROFILES_FILE ?= $(PROFILE)
export RMW_IMPLEMENTATION ?= rmw_fastrtps_cpp

.PHONY: venv demo test lint bench clean

venv: $(STAMP)

$(STAMP): requirements.txt setup.py setup.cfg package.xml vtt_ros/model/_soft_vi_kernel.c
	test -x $(BIN)/python || $(PYTHON) -m venv $(VENV)
	$(BIN)/python -m pip install --quiet --upgrade pip
	$(BIN)/python -m pip install --quiet -r requirements.txt
	$(BIN)/python -m pip install --quiet --no-deps -e .
	touch $@

$(DEV_STAMP): $(STAMP) requirements-dev.txt
	$(BIN)/python -m pip install --quiet -r requirements-dev.txt
	# the optional extras too (Ray: test/test_replay_fanout.py runs a local Ray cluster), pinned in requirements.txt
	$(BIN)/python -m pip install --quiet -e ".[ray]"
	touch $@

# The main job: the whole stack (bev_node + planner_node with the shipped checkpoint + controller_node) drives the
# ego closed-loop (log-sim) through the bundled sample bags: the hybrid planner (default), VTT with its gate, the rules
# baseline, constant velocity and the expert. Writes out/metrics.json, out/summary.md, out/figures/*.png, output bags.
demo: $(STAMP)
	$(BIN)/vtt-replay bags/ --mode log-sim --out out/ --planners hybrid vtt rules constant_velocity expert

test: $(DEV_STAMP)
	$(BIN)/ruff check .
	$(BIN)/python -m pytest -q

lint: $(DEV_STAMP)
	$(BIN)/ruff check .

# Benchmarks (about 20 min): BEV, model stages torch / ONNX / int8, full stack, MPC, replay, training,
# stack latency at 20 Hz input and capacity at 30 Hz input.
bench: $(STAMP)
	$(BIN)/python bench/bench_bev.py
	$(BIN)/python bench/bench_mpc.py
	$(BIN)/python bench/bench_cli_help.py
	OMP_NUM_THREADS=1 $(BIN)/python -m bench.bench_suite
	OMP_NUM_THREADS=1 $(BIN)/python bench/bench_stack_latency.py --runtime torch int8
	OMP_NUM_THREADS=1 $(BIN)/python bench/bench_stack_latency.py --harness vehicle --rate-hz 30 \
		--out bench/stack_capacity.json

clean:
	rm -rf out build install log
