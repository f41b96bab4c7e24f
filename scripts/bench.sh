#!/usr/bin/env bash
# Benchmarks (not part of the tests): criterion micro-benchmarks of fmi2DoStep, the road and fmi2GetReal,
# printed as ratios, then the Python-side benchmarks (fmpy against a trivial FMU, memory per
# instance, the paper study sequential and on Dask). See docs/performance.md.
set -euo pipefail
root="$(cd "$(dirname "${BASH_SOURCE[0]}")/.." && pwd)"
cd "$root"
scripts/setup.sh
scripts/build_fmu.sh >/dev/null
# The trivial one-state FMU from the same crate, for the importer's own cost.
cargo build --release --quiet --features trivial-model --target-dir target/trivial --lib --bin package-fmu
CARGO_TARGET_DIR=target/trivial cargo run --release --quiet --features trivial-model --target-dir target/trivial \
  --bin package-fmu -- --out target/trivial/fmu >/dev/null
# The criterion benchmarks are their own package (benches/Cargo.toml), outside the tests' build.
bench=(cargo bench --quiet -p quarter_car_air_suspension-benches)
"${bench[@]}" --bench step -- --warm-up-time 1 --measurement-time "${BENCH_SECONDS:-3}" >/dev/null 2>&1
"${bench[@]}" --bench get_real -- --warm-up-time 1 --measurement-time "${BENCH_SECONDS:-3}" >/dev/null 2>&1
.venv/bin/python scripts/bench_report.py
.venv/bin/qcar bench
