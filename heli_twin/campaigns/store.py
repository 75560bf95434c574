"""A campaign's results on disk: rows streamed to ``results.csv`` as cases finish, then sorted,
with ``results.parquet`` and ``summary.json`` beside them.

A campaign declares its columns up front, so every row of a CSV has the same fields and a row
can be appended the moment its case finishes (flushed and fsynced: an interrupted campaign
keeps every finished case).  ``finished()`` reads the case ids back for ``--resume``; a torn
last line (a case interrupted while it was written) is dropped and its case runs again.
Columns whose values depend on the machine's speed end in ``_wall_s``, ``_us`` or ``_ns``.
"""

from __future__ import annotations

import csv
import json
import math
import os
from pathlib import Path

from controllers.errors import CampaignError

WALL_SUFFIXES = ("_wall_s", "_us", "_ns")  #: columns that hold timings (differ run to run)
CSV_NAME, PARQUET_NAME, SUMMARY_NAME = "results.csv", "results.parquet", "summary.json"


def _cell(value) -> str:
    if value is None:
        return ""
    if isinstance(value, bool):
        return "true" if value else "false"
    if isinstance(value, float):
        return "" if math.isnan(value) else repr(value)  # repr: every bit of a double
    return str(value)


class ResultStore:
    """Rows of one campaign in ``folder/results.csv`` (``columns`` in this order)."""

    def __init__(self, folder: str | Path, columns: list[str], campaign: str) -> None:
        self.folder = Path(folder)
        self.columns = list(columns)
        self.campaign = campaign
        self.path = self.folder / CSV_NAME
        try:
            self.folder.mkdir(parents=True, exist_ok=True)
            probe = self.folder / ".write-test"
            probe.write_text("ok")
            probe.unlink()
        except OSError as exc:
            raise CampaignError(f"cannot write the campaign's results to {self.folder}: "
                                f"{exc.strerror or exc}; choose another --out") from None

    # --- resume -----------------------------------------------------------------------
    def read(self) -> list[dict]:
        """The complete rows already on disk (a torn or foreign line is dropped)."""
        if not self.path.exists():
            return []
        with open(self.path, newline="") as f:
            reader = csv.reader(f)
            header = next(reader, None)
            if header is None:
                return []
            if header != self.columns:
                raise CampaignError(f"{self.path} holds another campaign's columns; use another --out "
                                    "or delete it (resume needs the same campaign and options)")
            return [dict(zip(header, row)) for row in reader if len(row) == len(header)]

    def finished(self) -> set[int]:
        """Case ids whose rows are all on disk (the case's row count is in each row)."""
        counts: dict[int, int] = {}
        expected: dict[int, int] = {}
        for row in self.read():
            case = int(row["case"])
            counts[case] = counts.get(case, 0) + 1
            expected[case] = int(row["rows_in_case"])
        return {c for c, n in counts.items() if n >= expected[c]}

    def start(self, done: set[int]) -> None:
        """Open for appending, keeping the rows of the finished cases ``done`` (empty: a fresh start)."""
        keep = self.read() if done else []
        self._rewrite([r for r in keep if int(r["case"]) in done])
        self._file = open(self.path, "a", newline="")
        self._writer = csv.writer(self._file)

    def _rewrite(self, rows: list[dict]) -> None:
        """The CSV replaced atomically by the header and ``rows`` (temporary file, then rename)."""
        tmp = self.path.with_suffix(".csv.tmp")
        with open(tmp, "w", newline="") as f:
            w = csv.writer(f)
            w.writerow(self.columns)
            for row in rows:
                w.writerow([row[c] for c in self.columns])
        os.replace(tmp, self.path)

    def append(self, rows: list[dict]) -> None:
        """Write one case's rows and flush them to disk."""
        for row in rows:
            unknown = set(row) - set(self.columns)
            if unknown:
                raise CampaignError(f"row has columns the campaign does not declare: {sorted(unknown)}")
            self._writer.writerow([_cell(row.get(c)) for c in self.columns])
        self._file.flush()
        os.fsync(self._file.fileno())

    # --- the end ----------------------------------------------------------------------
    def finish_rows(self) -> list[dict]:
        """Close the stream, sort the CSV by (case, row), write the Parquet copy; the typed rows."""
        self._file.close()
        rows = self.read()
        rows.sort(key=lambda r: (int(r["case"]), int(r["row"])))
        self._rewrite(rows)
        typed = [typed_row(r) for r in rows]
        write_parquet(self.folder / PARQUET_NAME, typed, self.columns)
        return typed

    def write_summary(self, summary: dict) -> Path:
        path = self.folder / SUMMARY_NAME
        path.write_text(json.dumps(summary, indent=2, default=str))
        return path


def typed_row(row: dict) -> dict:
    """A CSV row with numbers and booleans back as Python values ("" is None)."""
    out: dict = {}
    for k, v in row.items():
        if v == "":
            out[k] = None
        elif v in ("true", "false"):
            out[k] = v == "true"
        else:
            try:
                out[k] = int(v)
            except ValueError:
                try:
                    out[k] = float(v)
                except ValueError:
                    out[k] = v
    return out


def write_parquet(path: Path, rows: list[dict], columns: list[str]) -> None:
    """The rows as a Parquet table (pyarrow), each column typed from its values."""
    import pyarrow as pa
    import pyarrow.parquet as pq

    data = {}
    for c in columns:
        values = [r.get(c) for r in rows]
        kinds = {type(v) for v in values if v is not None}
        if kinds <= {int, float} and float in kinds:
            values = [None if v is None else float(v) for v in values]
        elif len(kinds) > 1:
            values = [None if v is None else str(v) for v in values]
        data[c] = values
    pq.write_table(pa.table(data), path)
