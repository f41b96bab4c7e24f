#!/usr/bin/env bash
# The main job: build the FMU and simulate the paper's reference case (class B, 20 m/s, the
# embedded defaults, the paper's Fig. 3) with fmpy; prints a_wb, DLC and the comfort level, writes
# out/fig3_time_history.png and .csv.
set -euo pipefail
root="$(cd "$(dirname "${BASH_SOURCE[0]}")/.." && pwd)"
cd "$root"
scripts/setup.sh
scripts/build_fmu.sh
scripts/qcar.sh --fmu target/fmu/QuarterCarAirSuspension.fmu fig3 --out out "$@"
