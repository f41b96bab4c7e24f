#!/usr/bin/env bash
# Bounded fuzzing of the C ABI with cargo-fuzz (libFuzzer + AddressSanitizer):
#   deserialize_state  fmi2DeSerializeFMUstate on arbitrary bytes (raw, CRC-fixed, edited valid states)
#   call_sequence      random sequences of FMI calls with random arguments on up to 3 instances:
#                      variables from the generated table, start times up to 1e300, tiny and huge
#                      steps, edited FMU states, two threads on one instance, freed pointers
#   fmi3_call_sequence the same through fmi3* (CS with and without Event Mode, ME), state bytes too
# Usage: scripts/fuzz.sh [seconds per target, default 60]. Prints the cases run; exits non-zero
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
for target in deserialize_state call_sequence fmi3_call_sequence; do
  mkdir -p "corpus/$target"
  log="$(mktemp)"
  if ! cargo fuzz run -O "$target" "corpus/$target" -- -max_total_time="$seconds" -timeout="$timeout" -rss_limit_mb=4096 >"$log" 2>&1; then
    tail -n 40 "$log"
    echo "fuzz: $target FAILED (crash input under fuzz/artifacts/$target/)"
    exit 1
  fi
  runs="$(grep -oE 'Done [0-9]+ runs' "$log" | tail -n 1)"
  echo "fuzz: $target: ${runs:-?} in ${seconds} s, no crash"
  rm -f "$log"
done
