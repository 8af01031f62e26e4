"""The results file of a sweep: an append-only table, CSV or JSON lines.

Each finished chunk's rows are appended at once, so an interrupted sweep
resumes from what the file holds.
"""

from __future__ import annotations

import csv
import io
import json
import math
import os
from collections.abc import Mapping, Sequence
from pathlib import Path
from typing import Any

from ..errors import ResultsFileError

__all__ = ["HEAD_KEYS", "ResultsFile", "cell", "jsonable", "read_results"]

#: Columns every results file starts with.
HEAD_KEYS = ("index", "scenario", "controller")


def cell(value) -> str:
    """Text of one CSV cell: numbers as repr (exact round trip), lists as JSON, None empty."""
    if value is None:
        return ""
    if isinstance(value, bool):
        return str(value)
    if isinstance(value, (list, tuple, dict)):
        return json.dumps(value)
    if isinstance(value, float):
        return str(value + 0.0)  # -0.0 is written 0.0
    return str(value)


def _parsecell(text: str):
    if text == "":
        return None
    if text in ("True", "False"):
        return text == "True"
    if text[0] in "[{":
        try:
            return json.loads(text)
        except json.JSONDecodeError:
            return text
    try:
        return int(text)
    except ValueError:
        pass
    try:
        return float(text)
    except ValueError:
        return text


def jsonable(value):
    if isinstance(value, tuple):
        return list(value)
    if isinstance(value, float) and not math.isfinite(value):
        return None
    return value


class ResultsFile:
    """Append-only results table with a fixed header, CSV or JSON lines."""

    def __init__(self, path: Path, columns: Sequence[str]):
        self.path = path
        self.columns = list(columns)
        self.jsonl = path.suffix.lower() in (".jsonl", ".ndjson")

    def format(self, rows: Sequence[Mapping[str, Any]]) -> str:
        if self.jsonl:
            return "".join(json.dumps({c: jsonable(row.get(c)) for c in self.columns}) + "\n" for row in rows)
        buf = io.StringIO()
        writer = csv.writer(buf, lineterminator="\n")
        writer.writerows([[cell(row.get(c)) for c in self.columns] for row in rows])
        return buf.getvalue()

    def header(self) -> str:
        if self.jsonl:
            return ""
        buf = io.StringIO()
        csv.writer(buf, lineterminator="\n").writerow(self.columns)
        return buf.getvalue()

    def existing(self) -> list[dict]:
        """Rows already written; drops a last line cut short by an interruption."""
        if not self.path.exists() or self.path.stat().st_size == 0:
            return []
        raw = self.path.read_bytes()
        if not raw.endswith(b"\n"):
            keep = raw.rfind(b"\n") + 1
            with self.path.open("r+b") as fh:
                fh.truncate(keep)
            raw = raw[:keep]
        text = raw.decode("utf-8")
        if self.jsonl:
            return [json.loads(line) for line in text.splitlines() if line.strip()]
        lines = list(csv.reader(io.StringIO(text)))
        if not lines:
            return []
        if lines[0] != self.columns:
            raise ResultsFileError(
                f"{self.path} holds a sweep with other columns ({', '.join(lines[0][:6])}, ...); "
                "give a new file or delete it",
                field="out",
            )
        return [dict(zip(self.columns, line, strict=True)) for line in lines[1:]]

    def append(self, rows: Sequence[Mapping[str, Any]]) -> None:
        new = not self.path.exists() or self.path.stat().st_size == 0
        with self.path.open("a", encoding="utf-8", newline="") as fh:
            fh.write((self.header() if new else "") + self.format(rows))
            fh.flush()
            os.fsync(fh.fileno())


def read_results(path: str | Path) -> list[dict]:
    """The rows of a results file written by :func:`run_sweep`, values parsed."""
    path = Path(path)
    if not path.is_file():
        raise ResultsFileError(f"results file {str(path)!r} does not exist")
    text = path.read_text(encoding="utf-8")
    if path.suffix.lower() in (".jsonl", ".ndjson"):
        return [json.loads(line) for line in text.splitlines() if line.strip()]
    reader = csv.DictReader(io.StringIO(text))
    return [{k: _parsecell(v) for k, v in row.items()} for row in reader]
