# lanempc: every check in one command (`make test`), plus helpers.
# Needs only the Rust toolchain and Python 3 (>= 3.9; 3.11 tested).

PYTHON ?= python3
VENV   := .venv
VPY    := $(VENV)/bin/python
FUZZ_CASES ?= 1000000

.PHONY: help test fmt fmt-check clippy cargo-test py-test venv bench bench-py bench-json run fixtures package-check fuzz

help: ## list the targets
	@grep -E '^[a-z-]+:.*## ' $(MAKEFILE_LIST) | awk 'BEGIN {FS = ":.*## "}; {printf "  make %-11s %s\n", $$1, $$2}'

test: fmt-check clippy cargo-test py-test ## every check: fmt, clippy -D warnings, cargo tests (incl. doc tests), pytest

fmt: ## format the Rust code
	cargo fmt --all

fmt-check:
	cargo fmt --all -- --check

clippy:
	cargo clippy --workspace --all-targets -- -D warnings

# lanempc-py and benches have no Rust tests (their code is checked by clippy
# above; the bindings by pytest, through the release build pip makes); leaving
# them out saves a debug build of pyo3, numpy and criterion.
cargo-test:
	cargo test --workspace --exclude lanempc-py --exclude benches

$(VPY):
	$(PYTHON) -m venv $(VENV)
	$(VPY) -m pip install --upgrade pip

venv: $(VPY) ## create .venv and install lanempc (editable) with its test, ROS 2 and Ray extras
	$(VPY) -m pip install -e '.[test,ros,ray]'

py-test: venv
	$(VPY) -m mypy.stubtest lanempc
	$(VPY) -m pytest -q

bench-py: venv ## side-by-side Python benches: lane pipeline vs OpenCV, MPC step vs OSQP and cvxpy
	$(VPY) -m pip install -e '.[bench]'
	$(VPY) benches/python/lane_pipeline.py
	$(VPY) benches/python/mpc_step.py

bench-json: venv ## bench.json at the root: every side-by-side figure of one run (lane vs OpenCV, MPC vs OSQP, camera loop)
	$(VPY) -m pip install -e '.[bench]'
	$(VPY) benches/python/bench_json.py --out bench.json
	$(VPY) benches/python/bench_table.py bench.json

bench: ## criterion benchmarks (cargo bench -p benches)
	cargo bench -p benches

fuzz: venv ## fuzz every parser and the MPC step (Rust) and drive.py's MAVLink handling (Python), FUZZ_CASES inputs per target (default 10^6; hours)
	cargo run --profile fuzz -p lanempc-fuzz -- --cases $(FUZZ_CASES)
	$(VPY) fuzz/python/fuzz_mavlink.py --examples $(FUZZ_CASES)

run: ## the main job: the seed experiment
	cargo run --release -p testbed

package-check: ## cargo package + cargo doc for the crates; wheel and sdist installed in fresh venvs and smoke-tested
	scripts/package/check.sh

fixtures: $(VPY) ## regenerate the reference fixtures from the peer libraries
	$(VPY) -m pip install -e '.[fixtures]'
	for s in scripts/fixtures/*.py; do $(VPY) $$s || exit 1; done
