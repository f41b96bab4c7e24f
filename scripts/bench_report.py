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
    print("road cost per sample (criterion mean):")
    road = {h: estimate("road_sample", str(h)) for h in (100, 1000, 10000)}
    for h, ns in road.items():
        print(f"  {h:6d} harmonics: {ns:6.2f} ns ({ns / road[100]:.3f} x the 100-harmonic cost)")
    target = 150.0
    print(f"target doStep(1 ms) <= {target:.0f} ns: {'met' if default <= target else 'missed'} ({default:.0f} ns)")
    return 0


if __name__ == "__main__":
    sys.exit(main())
