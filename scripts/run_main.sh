#!/usr/bin/env bash
# The main job: build the FMU and simulate the paper's reference case (class B, 20 m/s, the
# embedded defaults) with fmpy; prints a_wb, DLC and the comfort level, writes out/reference_case.png.
set -euo pipefail
root="$(cd "$(dirname "${BASH_SOURCE[0]}")/.." && pwd)"
cd "$root"
scripts/setup.sh
scripts/build_fmu.sh
.venv/bin/python scripts/reference_case.py --fmu target/fmu/QuarterCarAirSuspension.fmu --out out "$@"
