"""Rewrites the variable table at the end of README.md from the model description of the built
FMU (see variables_table.py; run scripts/build_fmu.sh first)."""

from pathlib import Path

from variables_table import table

readme = Path(__file__).resolve().parents[1] / "README.md"
text = readme.read_text()
start = text.index("| # | name | causality |")
end = text.find("\n\n", start)
tail = "" if end < 0 else text[end:]
readme.write_text(text[:start] + table() + (tail if tail else "\n"))
