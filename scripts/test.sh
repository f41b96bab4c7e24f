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
# The fuzz targets' build (AddressSanitizer, its own target directory) needs nothing the tests
# make: started now at the lowest priority, it takes the cores the tests leave idle (pytest and
# valgrind run mostly on one) instead of running alone at the end.
fuzz_build_log="$(mktemp)"
nice -n 19 scripts/fuzz.sh --build >"$fuzz_build_log" 2>&1 &
fuzz_build=$!
# A failing step ends the script: the build beside it ends too.
trap 'pkill -P "$fuzz_build" 2>/dev/null || true; kill "$fuzz_build" 2>/dev/null || true' EXIT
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
if ! wait "$fuzz_build"; then
  cat "$fuzz_build_log"
  echo "fuzz: building the targets failed"
  exit 1
fi
trap - EXIT
rm -f "$fuzz_build_log"
scripts/fuzz.sh "${FUZZ_SECONDS:-20}"
