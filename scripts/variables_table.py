"""Prints the Markdown table of the FMU's variables from modelDescription/modelDescription.xml
(the README embeds it; a test checks that the README's copy is current)."""

from __future__ import annotations

import sys
import xml.etree.ElementTree as ET
from pathlib import Path

SOURCE = Path(__file__).resolve().parents[1] / "modelDescription" / "modelDescription.xml"


def table() -> str:
    root = ET.parse(SOURCE).getroot()
    rows = ["| # | name | causality | type | unit | start | description |", "|---|---|---|---|---|---|---|"]
    for i, v in enumerate(root.find("ModelVariables"), start=1):
        t = v[0]
        kind = t.get("declaredType") or t.tag
        rows.append(
            f"| {i} | `{v.get('name')}` | {v.get('causality')} | {kind} | {t.get('unit', '')} | "
            f"{t.get('start', '')} | {v.get('description')} |"
        )
    return "\n".join(rows)


if __name__ == "__main__":
    sys.stdout.write(table() + "\n")
