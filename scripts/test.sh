#!/usr/bin/env bash
# Runs every test: ruff over all Python (lint and format), Rust unit and property tests, Rust
# integration tests that import the packaged FMU with the fmi crate, the pytest suite that drives
# the packaged FMU through fmpy, the valgrind leak checks (LEAK_CYCLES, default 1000) and bounded
# fuzzing (FUZZ_SECONDS per target, default 20).
set -euo pipefail
root="$(cd "$(dirname "${BASH_SOURCE[0]}")/.." && pwd)"
cd "$root"
scripts/setup.sh
scripts/build_fmu.sh
export QCAR_FMU="$root/target/fmu/QuarterCarAirSuspension.fmu"
echo "== ruff (lint and format of all Python, pyproject.toml)"
.venv/bin/ruff check .
.venv/bin/ruff format --check .
echo "== cargo test"
cargo test --release
echo "== pytest"
.venv/bin/python -m pytest -q tests/python
echo "== leak check (valgrind)"
scripts/leak_check.sh "${LEAK_CYCLES:-1000}"
echo "== fuzzing (bounded)"
scripts/fuzz.sh "${FUZZ_SECONDS:-20}"
