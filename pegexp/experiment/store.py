"""Durable results: a results folder holding an SQLite database of finished jobs.

Layout of a results folder (``DIR``)::

    DIR/results.sqlite     meta (fingerprint, kind, columns) and one row per finished job
    DIR/traces/NNNNN.npz   one time series per job, written (atomically) before its row
    DIR/run.json           the protocol as run, its hash, versions, times (written by the runner)
    DIR/trials.csv         the rows of the database, sorted by job index (rewritten atomically)

Each finished job is committed in its own transaction, so after a crash or
``kill -9`` the database holds exactly the jobs that finished; a trace file
without its row is simply written again. A folder belongs to one
*fingerprint* (the protocol's sha256 plus the row layout): opening it with
another is refused unless the caller asks for a fresh start.

Generic over the kind of job: the protocol runner stores trials, the haptic
sweep can store its own rows with its own columns.
"""

from __future__ import annotations

import contextlib
import csv
import io
import json
import math
import shutil
import sqlite3
from collections.abc import Iterable, Mapping, Sequence
from pathlib import Path
from typing import Any

from pegexp._atomic import write_text_atomic

DB_NAME = "results.sqlite"
TRACES_DIR = "traces"
_SQL_TYPES = {str: "TEXT", int: "INTEGER", float: "REAL", bool: "INTEGER"}


class ResultsDirError(Exception):
    """A results folder that cannot be used as asked (foreign, not a results folder, ...)."""


def trace_path(out_dir: Path, index: int) -> Path:
    return Path(out_dir) / TRACES_DIR / f"{index:05d}.npz"


def write_json_atomic(path: Path, data: Any) -> None:
    write_text_atomic(path, json.dumps(data, indent=2, ensure_ascii=False) + "\n")


def _csv_cell(value: Any) -> Any:
    if value is None or (isinstance(value, float) and math.isnan(value)):
        return ""
    if isinstance(value, float):
        return repr(value)
    return value


def write_csv_atomic(path: Path, columns: Sequence[str], rows: Iterable[Mapping[str, Any]]) -> None:
    """CSV with a header; floats in shortest round-trip form, NaN/None as an empty cell."""
    buf = io.StringIO()
    writer = csv.writer(buf, lineterminator="\n")
    writer.writerow(columns)
    for row in rows:
        writer.writerow([_csv_cell(row[c]) for c in columns])
    write_text_atomic(path, buf.getvalue())


def _is_results_dir(path: Path) -> bool:
    return (path / DB_NAME).is_file()


def _read_fingerprint(path: Path) -> str | None:
    try:
        con = sqlite3.connect(f"file:{path / DB_NAME}?mode=ro", uri=True)
    except sqlite3.Error:
        return None
    try:
        row = con.execute("SELECT value FROM meta WHERE key = 'fingerprint'").fetchone()
    except sqlite3.Error:
        return None
    finally:
        con.close()
    return None if row is None else row[0]


def check_results_dir(out_dir: Path, fingerprint: str, *, fresh: bool) -> str:
    """Say what opening ``out_dir`` would do, writing nothing: 'new', 'resume' or 'fresh'.

    Raises :class:`ResultsDirError` when the folder is foreign and ``fresh`` is
    false, or exists, is not empty and is not a results folder (never cleared).
    """
    out_dir = Path(out_dir)
    if out_dir.exists() and not out_dir.is_dir():
        raise ResultsDirError(f"{out_dir}: exists and is not a folder")
    if not out_dir.exists() or not any(out_dir.iterdir()):
        return "new"
    if not _is_results_dir(out_dir):
        raise ResultsDirError(
            f"{out_dir}: not empty and not a pegexp results folder (no {DB_NAME}); "
            "choose another --out"
        )
    if fresh:
        return "fresh"
    found = _read_fingerprint(out_dir)
    if found is not None and found != fingerprint:  # None: killed before its first commit
        raise ResultsDirError(
            f"{out_dir}: holds results of a different protocol (or pegexp row layout); "
            "use --fresh to discard them or --out to choose another folder"
        )
    return "resume"


def clear_results_dir(out_dir: Path) -> None:
    """Empty a results folder (only ever called on one that holds a results database)."""
    out_dir = Path(out_dir)
    if not _is_results_dir(out_dir):
        raise ResultsDirError(f"{out_dir}: not a pegexp results folder; refusing to clear it")
    for child in out_dir.iterdir():
        if child.is_dir() and not child.is_symlink():
            shutil.rmtree(child)
        else:
            child.unlink()


class ResultsStore:
    """The database of a results folder: a ``meta`` table and one table of rows keyed by index.

    ``columns`` maps each row column (besides the index ``key``) to its Python
    type (str, int, float or bool). Two bookkeeping columns, ``wall_time_s`` and
    ``finished_at``, are kept in the database only (they differ run to run).
    """

    def __init__(
        self,
        out_dir: Path,
        *,
        key: str,
        columns: Mapping[str, type],
        fingerprint: str,
        kind: str,
    ) -> None:
        self.out_dir = Path(out_dir)
        self.key = key
        self.columns = dict(columns)
        for name, tp in self.columns.items():
            if tp not in _SQL_TYPES:
                raise TypeError(f"column {name}: unsupported type {tp!r}")
        self.out_dir.mkdir(parents=True, exist_ok=True)
        # traces/ appears with the first trace written (a sweep writes none).
        for stale in (self.out_dir / TRACES_DIR).glob("*.tmp"):
            stale.unlink()  # left by a killed writer; the row was never committed
        self._con = sqlite3.connect(self.out_dir / DB_NAME, isolation_level=None)
        self._con.execute("PRAGMA synchronous = FULL")
        cols = ", ".join(f'"{n}" {_SQL_TYPES[t]}' for n, t in self.columns.items())
        with self._transaction():
            self._con.execute("CREATE TABLE IF NOT EXISTS meta (key TEXT PRIMARY KEY, value TEXT)")
            self._con.execute(
                f'CREATE TABLE IF NOT EXISTS rows ("{key}" INTEGER PRIMARY KEY, {cols}, '
                "wall_time_s REAL, finished_at TEXT)"
            )
            found = self.get_meta("fingerprint")
            if found is None:
                self._set_meta("fingerprint", fingerprint)
                self._set_meta("kind", kind)
                self._set_meta("columns", json.dumps(list(self.columns)))
            elif found != fingerprint:
                raise ResultsDirError(f"{self.out_dir}: holds results of a different protocol")

    @contextlib.contextmanager
    def _transaction(self):
        self._con.execute("BEGIN IMMEDIATE")
        try:
            yield
        except BaseException:
            self._con.execute("ROLLBACK")
            raise
        self._con.execute("COMMIT")

    def close(self) -> None:
        self._con.close()

    def __enter__(self) -> ResultsStore:
        return self

    def __exit__(self, *exc: object) -> None:
        self.close()

    def get_meta(self, key: str) -> str | None:
        row = self._con.execute("SELECT value FROM meta WHERE key = ?", (key,)).fetchone()
        return None if row is None else row[0]

    def _set_meta(self, key: str, value: str) -> None:
        self._con.execute("INSERT OR REPLACE INTO meta VALUES (?, ?)", (key, value))

    def set_meta(self, key: str, value: str) -> None:
        with self._transaction():
            self._set_meta(key, value)

    def done(self) -> set[int]:
        return {r[0] for r in self._con.execute(f'SELECT "{self.key}" FROM rows')}

    def add(self, index: int, row: Mapping[str, Any], *, wall_time_s: float, finished_at: str):
        """Commit one finished job (its own transaction)."""
        names = [self.key, *self.columns, "wall_time_s", "finished_at"]
        values = [index, *(row[c] for c in self.columns), wall_time_s, finished_at]
        marks = ", ".join("?" for _ in names)
        quoted = ", ".join(f'"{n}"' for n in names)
        with self._transaction():
            self._con.execute(f"INSERT INTO rows ({quoted}) VALUES ({marks})", values)

    def rows(self) -> list[dict[str, Any]]:
        """Every finished row, sorted by index; bools restored, NULL (stored NaN) as None."""
        names = [self.key, *self.columns]
        quoted = ", ".join(f'"{n}"' for n in names)
        out = []
        for values in self._con.execute(f'SELECT {quoted} FROM rows ORDER BY "{self.key}"'):
            row = dict(zip(names, values, strict=True))
            for name, tp in self.columns.items():
                if tp is bool and row[name] is not None:
                    row[name] = bool(row[name])
            out.append(row)
        return out

    def wall_times(self) -> dict[int, float]:
        q = f'SELECT "{self.key}", wall_time_s FROM rows'
        return {int(i): float(w) for i, w in self._con.execute(q)}

    def write_csv(self, path: Path) -> None:
        write_csv_atomic(path, [self.key, *self.columns], self.rows())
