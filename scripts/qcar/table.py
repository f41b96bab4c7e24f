"""Result tables that survive crashes: a header first, whole rows only, each flushed to disk as
its case finishes. Opening a table repairs what a crash can leave (an empty file, a truncated
last row) and says so."""

from __future__ import annotations

import csv
import io
import json
import math
import os
from pathlib import Path

import pandas as pd

from .errors import QcarError


def case_key(case: dict) -> str:
    return json.dumps(case, sort_keys=True, default=str)


def _cell(value) -> str:
    if value is None or (isinstance(value, float) and math.isnan(value)):
        return ""
    if isinstance(value, bool):
        return "true" if value else "false"
    if isinstance(value, float):
        return repr(value)  # shortest round-trip form: the table keeps every bit
    return str(value)


class Table:
    """An append-only CSV of sweep rows keyed by the `case` column."""

    def __init__(self, path: Path, columns: list[str]):
        self.path = Path(path)
        self.columns = list(columns)
        self.notes: list[str] = []
        self.rows: list[dict] = []  # the rows already in the file (repaired)
        self._file = None
        self._load()

    def _load(self):
        path = self.path
        try:
            path.parent.mkdir(parents=True, exist_ok=True)
        except OSError as e:
            raise QcarError(f"cannot create the directory of {path}: {e.strerror}") from None
        if not path.exists():
            self._rewrite([])
            return
        text = path.read_text(encoding="utf-8", errors="replace")
        if not text.strip():
            self.notes.append(f"{path} was empty (left by an interrupted run); started it anew")
            self._rewrite([])
            return
        lines = text.splitlines(keepends=True)
        header = next(csv.reader([lines[0]]))
        if "case" not in header or "status" not in header:
            raise QcarError(
                f"{path} is not a qcar sweep table (its header has no case/status column); choose another --table"
            )
        rows, dropped = [], 0
        for line in lines[1:]:
            if not line.endswith("\n"):  # the last row of a crash: never whole
                dropped += 1
                continue
            fields = next(csv.reader([line]), [])
            if len(fields) != len(header):
                dropped += 1
                continue
            rows.append(dict(zip(header, fields)))
        columns = self.columns + [c for c in header if c not in self.columns]
        if dropped or header != columns or not lines[0].endswith("\n"):
            if dropped:
                self.notes.append(f"repaired {path}: dropped {dropped} truncated row(s), kept {len(rows)}")
            self.columns = columns
            self._rewrite(rows)
        self.rows = rows

    def _rewrite(self, rows: list[dict]):
        """Writes header and rows to a temporary file and moves it over the table."""
        tmp = self.path.with_name(self.path.name + ".tmp")
        try:
            with open(tmp, "w", newline="", encoding="utf-8") as f:
                w = csv.writer(f)
                w.writerow(self.columns)
                for row in rows:
                    w.writerow([row.get(c, "") for c in self.columns])
                f.flush()
                os.fsync(f.fileno())
            os.replace(tmp, self.path)
        except OSError as e:
            raise QcarError(f"cannot write {self.path}: {e.strerror}") from None

    def done(self, counts=lambda row: True) -> set[str]:
        """Keys of the cases whose latest row (of those `counts` accepts) is ok."""
        latest = {}
        for row in self.rows:
            if counts(row):
                latest[row["case"]] = row.get("status")
        return {k for k, s in latest.items() if s == "ok"}

    def append(self, row: dict):
        """Writes one whole row and flushes it to disk."""
        if self._file is None:
            try:
                self._file = open(self.path, "a", newline="", encoding="utf-8")
            except OSError as e:
                raise QcarError(f"cannot write {self.path}: {e.strerror}") from None
        buf = io.StringIO()
        csv.writer(buf).writerow([_cell(row.get(c)) for c in self.columns])
        self._file.write(buf.getvalue())
        self._file.flush()
        os.fsync(self._file.fileno())

    def close(self):
        if self._file is not None:
            self._file.close()
            self._file = None


def load_table(path: Path) -> pd.DataFrame:
    """The table as a DataFrame, one row per case (the latest)."""
    path = Path(path)
    if not path.exists() or path.stat().st_size == 0:
        return pd.DataFrame()
    table = pd.read_csv(path, keep_default_na=False, na_values=[""])
    return table.drop_duplicates("case", keep="last") if "case" in table else table
