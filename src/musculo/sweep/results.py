"""The results file of a sweep: an append-only table, CSV or JSON lines, or Parquet.

Each finished chunk's rows are appended at once, so an interrupted sweep
resumes from what the file holds. Parquet files cannot be appended to: a
``.parquet`` table is written chunk by chunk as part files in the sidecar
folder ``FILE.parquet.parts/`` and combined into ``FILE.parquet`` (renamed
into place) once every row is there; a resumed sweep reads the parts.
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

from ..errors import PlantError, ResultsFileError
from ..files import replacing

__all__ = ["HEAD_KEYS", "ParquetResults", "ResultsFile", "cell", "jsonable", "open_results", "read_results"]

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


def _is_parquet(path: Path) -> bool:
    return path.suffix.lower() in (".parquet", ".pq")


def _pyarrow():
    try:
        import pyarrow as pa
        import pyarrow.parquet as pq
    except ImportError:
        raise PlantError('Parquet needs pyarrow: pip install "musculo[parquet]"', field="out") from None
    return pa, pq


class ResultsFile:
    """Append-only results table with a fixed header, CSV or JSON lines."""

    def __init__(self, path: Path, columns: Sequence[str]):
        self.path = path
        self.columns = list(columns)
        self.jsonl = path.suffix.lower() in (".jsonl", ".ndjson")
        #: values come back typed (JSON lines), not as CSV text
        self.typed = self.jsonl

    def finish(self) -> None:
        """Nothing to do: every chunk is already in the file."""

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
        """Rows already written; drops a last line cut short by an interruption.

        Raises
        ------
        ResultsFileError
            (``field`` ``"out"``) The file holds another sweep's columns, or
            is damaged: the message names the file and the line. The file is
            then left as it is.
        """
        if not self.path.exists() or self.path.stat().st_size == 0:
            return []
        raw = self.path.read_bytes()
        keep = len(raw) if raw.endswith(b"\n") else raw.rfind(b"\n") + 1
        # the whole lines are checked first: a damaged file or another sweep's is refused untouched
        rows = self._rows(raw[:keep])
        if keep < len(raw):
            with self.path.open("r+b") as fh:
                fh.truncate(keep)
        return rows

    def _rows(self, raw: bytes) -> list[dict]:
        if self.jsonl:
            return _json_lines(self.path, raw, "out")
        lines = _csv_rows(self.path, raw, "out")
        if not lines:
            return []
        if lines[0][1] != self.columns:
            raise ResultsFileError(
                f"{self.path} holds a sweep with other columns ({', '.join(lines[0][1][:6])}, ...); "
                "give a new file or delete it",
                field="out",
            )
        return [dict(zip(self.columns, cells, strict=True)) for _, cells in lines[1:]]

    def append(self, rows: Sequence[Mapping[str, Any]]) -> None:
        new = not self.path.exists() or self.path.stat().st_size == 0
        with self.path.open("a", encoding="utf-8", newline="") as fh:
            fh.write((self.header() if new else "") + self.format(rows))
            fh.flush()
            os.fsync(fh.fileno())


class ParquetResults:
    """A Parquet results table: one part file per chunk, combined when every row is there."""

    typed = True

    def __init__(self, path: Path, columns: Sequence[str]):
        _pyarrow()
        self.path = path
        self.columns = list(columns)
        self.parts = path.with_name(path.name + ".parts")

    def _row(self, row: Mapping[str, Any]) -> dict:
        return {c: jsonable(row.get(c)) for c in self.columns}

    def _read(self, path: Path) -> list[dict]:
        _, pq = _pyarrow()
        try:
            table = pq.read_table(path)
        except Exception as exc:  # pyarrow raises several types for a damaged file
            raise ResultsFileError(
                f"{path} is not a readable Parquet file ({exc}); delete it", field="out"
            ) from None
        if table.column_names != self.columns:
            raise ResultsFileError(
                f"{path} holds a sweep with other columns ({', '.join(table.column_names[:6])}, ...); "
                "give a new file or delete it",
                field="out",
            )
        return table.to_pylist()

    def existing(self) -> list[dict]:
        """Rows already written: the parts of an unfinished sweep, else the finished file."""
        if self.parts.is_dir():
            rows = []
            for p in sorted(self.parts.glob("part-*.parquet")):
                rows += self._read(p)
            return rows
        return self._read(self.path) if self.path.exists() else []

    def append(self, rows: Sequence[Mapping[str, Any]]) -> None:
        """Write one chunk's rows as a new part file (named by its first row's index)."""
        if not rows:
            return
        pa, pq = _pyarrow()
        if not self.parts.is_dir() and self.path.exists():
            # a finished file gets more rows: its rows become the first part
            self.parts.mkdir()
            first = self._read(self.path)
            self._write_part(pa, pq, first)
        self.parts.mkdir(exist_ok=True)
        self._write_part(pa, pq, [self._row(r) for r in rows])

    def _write_part(self, pa, pq, rows) -> None:
        first = min(int(r["index"]) for r in rows)
        with replacing(self.parts / f"part-{first:09d}.parquet") as tmp:
            pq.write_table(pa.Table.from_pylist(rows), tmp)

    def finish(self) -> None:
        """Combine the parts, in row order, into the Parquet file; then drop the parts."""
        if not self.parts.is_dir():
            return
        pa, pq = _pyarrow()
        import pyarrow.compute as pc

        files = sorted(self.parts.glob("part-*.parquet"))
        tables = [pq.read_table(p) for p in files]
        if tables:
            table = pa.concat_tables(tables, promote_options="permissive")
            order = pc.sort_indices(table, sort_keys=[("index", "ascending")])
            with replacing(self.path) as tmp:
                pq.write_table(table.take(order), tmp)
        for p in self.parts.iterdir():
            p.unlink()
        self.parts.rmdir()


def open_results(path: Path, columns: Sequence[str]) -> ResultsFile | ParquetResults:
    """The results table of ``path``: Parquet for ``.parquet``, JSON lines for ``.jsonl``, else CSV."""
    return ParquetResults(path, columns) if _is_parquet(path) else ResultsFile(path, columns)


def read_results(path: str | Path) -> list[dict]:
    """The rows of a results file written by :func:`run_sweep`, values parsed.

    Parameters
    ----------
    path : str or Path
        A CSV, JSON-lines (``.jsonl``, ``.ndjson``) or Parquet file.

    Returns
    -------
    list of dict
        One dict per row, keyed by the header's columns.

    Raises
    ------
    ResultsFileError
        The file does not exist, or is damaged: text that is not UTF-8, a
        line that is not JSON, a CSV row of another length than the header
        (the message names the file and the line), an unreadable Parquet file.
    """
    path = Path(path)
    if not path.is_file():
        raise ResultsFileError(f"results file {str(path)!r} does not exist")
    if _is_parquet(path):
        _, pq = _pyarrow()
        try:
            return pq.read_table(path).to_pylist()
        except Exception as exc:  # pyarrow raises several types for a damaged file
            raise ResultsFileError(f"{path} is not a readable Parquet file ({exc})") from None
    raw = path.read_bytes()
    if path.suffix.lower() in (".jsonl", ".ndjson"):
        return _json_lines(path, raw, None)
    lines = _csv_rows(path, raw, None)
    if not lines:
        return []
    header = lines[0][1]
    return [{k: _parsecell(v) for k, v in zip(header, cells, strict=True)} for _, cells in lines[1:]]


def _text(path: Path, raw: bytes, field: str | None) -> str:
    """``raw`` as UTF-8 text, or a :class:`ResultsFileError` naming the file and the line."""
    try:
        return raw.decode("utf-8")
    except UnicodeDecodeError as exc:
        line = raw[: exc.start].count(b"\n") + 1
        raise ResultsFileError(
            f"{path}, line {line}: not UTF-8 text, so not a results file musculo wrote; "
            "give a new file or delete it",
            field=field,
        ) from None


def _json_lines(path: Path, raw: bytes, field: str | None) -> list[dict]:
    """The rows of a JSON-lines file (blank lines skipped), or an error naming the file and the line."""
    rows = []
    for number, line in enumerate(_text(path, raw, field).splitlines(), start=1):
        if not line.strip():
            continue
        try:
            row = json.loads(line)
        except json.JSONDecodeError as exc:
            raise ResultsFileError(
                f"{path}, line {number}: not a JSON row ({exc.msg}); give a new file or delete it",
                field=field,
            ) from None
        if not isinstance(row, dict):
            raise ResultsFileError(
                f"{path}, line {number}: a JSON row is an object {{...}}, got {type(row).__name__}; "
                "give a new file or delete it",
                field=field,
            )
        rows.append(row)
    return rows


def _csv_rows(path: Path, raw: bytes, field: str | None) -> list[tuple[int, list[str]]]:
    """(line number, cells) of each row of a CSV file, the header first; every row as long as it.

    Blank lines are skipped. Raises :class:`ResultsFileError` naming the file
    and the line for text that is not UTF-8 or not CSV, and for a row with
    more or fewer cells than the header (a line cut short in the middle).
    """
    reader = csv.reader(io.StringIO(_text(path, raw, field), newline=""))
    rows: list[tuple[int, list[str]]] = []
    try:
        for cells in reader:
            if not cells:
                continue
            if rows and len(cells) != len(rows[0][1]):
                raise ResultsFileError(
                    f"{path}, line {reader.line_num}: {len(cells)} cells where the header has "
                    f"{len(rows[0][1])} (a damaged row); give a new file or delete it",
                    field=field,
                )
            rows.append((reader.line_num, cells))
    except csv.Error as exc:
        raise ResultsFileError(
            f"{path}, line {reader.line_num}: not CSV ({exc}); give a new file or delete it", field=field
        ) from None
    return rows
