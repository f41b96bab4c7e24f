#!/usr/bin/env bash
# Bounded fuzzing of the C ABI with cargo-fuzz (libFuzzer + AddressSanitizer):
#   deserialize_state  fmi2DeSerializeFMUstate on arbitrary bytes (raw, CRC-fixed, edited valid states)
#   call_sequence      random sequences of FMI calls with random arguments on up to 3 instances:
#                      variables from the generated table, start times up to 1e300, tiny and huge
#                      steps, edited FMU states, two threads on one instance, freed pointers
#   fmi3_call_sequence the same through fmi3* (CS with and without Event Mode, ME), state bytes too
#   body_call_sequence random FMI calls on the vehicle body beside quarter cars of the same binary
#                      (two models in one process): corner forces and their derivatives, output
#                      and directional derivatives, edited states handed across models
# Usage: scripts/fuzz.sh [seconds per target, default 60] | --build (installs cargo-fuzz if needed and
# builds the targets only: scripts/test.sh builds them beside the other tests). The body target gets a quarter of that
# and the others share the rest, so the total stays 3 x seconds. Prints the cases run; exits non-zero
# on a crash, a leak, or an input that runs longer than FUZZ_TIMEOUT seconds (default 30: one
# call must never hang); the input is in fuzz/artifacts/<target>/; add it as a regression test.
# cargo-fuzz needs nightly features; RUSTC_BOOTSTRAP=1 enables them on the stable toolchain.
set -euo pipefail
root="$(cd "$(dirname "${BASH_SOURCE[0]}")/.." && pwd)"
seconds="${1:-60}"
timeout="${FUZZ_TIMEOUT:-30}"
export RUSTC_BOOTSTRAP=1
if ! cargo fuzz --version >/dev/null 2>&1; then
  echo "fuzz: installing cargo-fuzz"
  cargo install cargo-fuzz --locked --quiet
fi
cd "$root/fuzz"
cargo fuzz build -O >/dev/null 2>&1 || cargo fuzz build -O
[ "$seconds" = --build ] && exit 0
body_seconds=$(( seconds / 4 > 0 ? seconds / 4 : 1 ))
quarter_car_seconds=$(( (3 * seconds - body_seconds) / 3 > 0 ? (3 * seconds - body_seconds) / 3 : 1 ))
for target in deserialize_state call_sequence fmi3_call_sequence body_call_sequence; do
  if [ "$target" = body_call_sequence ]; then t="$body_seconds"; else t="$quarter_car_seconds"; fi
  mkdir -p "corpus/$target"
  log="$(mktemp)"
  if ! cargo fuzz run -O "$target" "corpus/$target" -- -max_total_time="$t" -timeout="$timeout" -rss_limit_mb=4096 >"$log" 2>&1; then
    tail -n 40 "$log"
    echo "fuzz: $target FAILED (crash input under fuzz/artifacts/$target/)"
    exit 1
  fi
  runs="$(grep -oE 'Done [0-9]+ runs' "$log" | tail -n 1)"
  echo "fuzz: $target: ${runs:-?} in ${t} s, no crash"
  rm -f "$log"
done
