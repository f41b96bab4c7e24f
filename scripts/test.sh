#!/usr/bin/env bash
# Runs every test: Rust unit tests, Rust integration tests that import the packaged FMU with
# the fmi crate, and the pytest suite that drives the packaged FMU through fmpy.
set -euo pipefail
root="$(cd "$(dirname "${BASH_SOURCE[0]}")/.." && pwd)"
cd "$root"
scripts/setup.sh
scripts/build_fmu.sh
export QCAR_FMU="$root/target/fmu/QuarterCarAirSuspension.fmu"
echo "== cargo test"
cargo test --release
echo "== pytest"
.venv/bin/python -m pytest -q tests/python
