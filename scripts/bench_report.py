"""Reads criterion's estimates (target/criterion) and prints the step costs as ratios."""

from __future__ import annotations

import json
import sys
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]


def estimate(group: str, name: str) -> float:
    path = ROOT / "target" / "criterion" / group / name / "new" / "estimates.json"
    return json.loads(path.read_text())["mean"]["point_estimate"]


def main() -> int:
    steps = ["default", "linear_spring", "external_road", "evaluation_off", "all_off", "hand_written_linear"]
    base = estimate("doStep_1ms", "hand_written_linear")
    default = estimate("doStep_1ms", "default")
    print("fmi2DoStep(1 ms) through the C ABI (criterion mean):")
    print(
        f"  {'configuration':22s} {'ns':>8s} {'x hand-written':>15s} {'x default':>10s} {'x real time at 1 kHz':>22s}"
    )
    for name in steps:
        ns = estimate("doStep_1ms", name)
        print(f"  {name:22s} {ns:8.1f} {ns / base:15.2f} {ns / default:10.2f} {1e6 / ns:22.0f}")
    print("a co-simulation master's step at 1 ms, everything it calls (criterion mean):")
    master = {name: estimate("master_step_1ms", name) for name in ("default_read", "external_road_fed")}
    for label, name in (
        ("default: fmi2DoStep + fmi2GetReal(a_s)", "default_read"),
        ("external road: fmi2SetReal(q_in, dq_in) + fmi2DoStep + fmi2GetReal(F_t)", "external_road_fed"),
    ):
        print(f"  {label:72s} {master[name]:6.1f} ns")
    print("road cost per sample (criterion mean):")
    road = {h: estimate("road_sample", str(h)) for h in (100, 1000, 10000)}
    for h, ns in road.items():
        print(f"  {h:6d} harmonics: {ns:6.2f} ns ({ns / road[100]:.3f} x the 100-harmonic cost)")
    target = 100.0  # issue 15
    print(f"target doStep(1 ms) <= {target:.0f} ns: {'met' if default <= target else 'missed'} ({default:.0f} ns)")
    get_real()
    return 0


def get_real():
    """benches/get_real.rs: CPU time of the calling thread per call."""
    one = estimate("fmi2GetReal", "1 output")
    ten = estimate("fmi2GetReal", "10 outputs")
    state = estimate("fmi2GetReal", "1 state")
    print("fmi2GetReal through the C ABI (criterion mean, CPU time of the thread):")
    print(f"  1 output per call   {one:6.1f} ns")
    print(f"  10 outputs per call {ten:6.1f} ns ({ten / 10:.1f} ns per value)")
    print(f"  1 state per call    {state:6.1f} ns")
    print(f"  fmi2SetReal, 1 input {estimate('fmi2SetReal', '1 input'):6.1f} ns")
    print(f"target <= 10 ns per value: {'met' if ten / 10 <= 10 else 'missed'} at 10 per call, ", end="")
    print(f"{'met' if one <= 10 else 'missed'} at 1 per call")


if __name__ == "__main__":
    sys.exit(main())
