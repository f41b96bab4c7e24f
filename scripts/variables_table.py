"""Prints the Markdown table of the FMU's variables from its shipped modelDescription.xml, which
build.rs generates from modelDescription/quarter_car.xml (the README embeds the table; a test
checks that the README's copy is current).

The model description is read from the FMU given as the first argument, else from $QCAR_FMU,
else from target/fmu/QuarterCarAirSuspension.fmu (built by scripts/build_fmu.sh)."""

from __future__ import annotations

import os
import sys
import xml.etree.ElementTree as ET
import zipfile
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
DEFAULT_FMU = ROOT / "target" / "fmu" / "QuarterCarAirSuspension.fmu"


def fmu_path(path: str | os.PathLike | None = None) -> Path:
    return Path(path or os.environ.get("QCAR_FMU") or DEFAULT_FMU)


def table(path: str | os.PathLike | None = None) -> str:
    with zipfile.ZipFile(fmu_path(path)) as fmu:
        root = ET.fromstring(fmu.read("modelDescription.xml"))
    rows = [
        "| # | name | causality | type | unit | start | description |",
        "|---|---|---|---|---|---|---|",
    ]
    for i, v in enumerate(root.find("ModelVariables"), start=1):
        t = v[0]
        rows.append(
            f"| {i} | `{v.get('name')}` | {v.get('causality')} | {t.tag} | {t.get('unit', '')} | "
            f"{t.get('start', '')} | {v.get('description')} |"
        )
    return "\n".join(rows)


if __name__ == "__main__":
    sys.stdout.write(table(sys.argv[1] if len(sys.argv) > 1 else None) + "\n")
