#!/usr/bin/env bash
# Builds the cdylib and packs it with the generated modelDescription.xml into
# target/fmu/QuarterCarAirSuspension.fmu (see README, "How the FMU is built").
set -euo pipefail
root="$(cd "$(dirname "${BASH_SOURCE[0]}")/.." && pwd)"
cd "$root"
cargo build --release --lib --bin package-fmu
cargo run --release --quiet --bin package-fmu
