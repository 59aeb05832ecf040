"""Writing a run's files: a CSV streamed row by row, JSON that every parser reads, files written whole."""

from __future__ import annotations

import csv
import json
import math
import os
import time
from collections.abc import Sequence
from pathlib import Path


class StreamingCsv:
    """A CSV file written row by row as a run goes, flushed at least every ``flush_every`` s of wall time.

    UTF-8, through the csv module: a field with a comma, a quote or a line break (a task
    or a state named so) is quoted, so every row has the header's fields. A run that is
    stopped or killed leaves every row written until then; subclasses write their rows
    (:meth:`_row`) in ``__call__(trace)``, then call :meth:`_written_up_to`.
    """

    def __init__(self, path: Path, header: Sequence[str], *, flush_every: float = 1.0) -> None:
        self._file = path.open("w", encoding="utf-8", newline="")
        self._csv = csv.writer(self._file, lineterminator="\n")
        self._row = self._csv.writerow
        self._written = 0
        self._flush_every = flush_every
        self._last_flush = time.monotonic()
        self._row(header)

    def _written_up_to(self, rows: int) -> None:
        self._written = rows
        now = time.monotonic()
        if now - self._last_flush >= self._flush_every:
            self._file.flush()
            self._last_flush = now

    def close(self) -> None:
        self._file.close()


def write_summary(summary: dict, path: Path) -> None:
    """``summary.json``: strict JSON (:func:`strict_json`), keys sorted so that replays compare equal, written whole."""
    write_atomically(path, strict_json(summary))


def strict_json(data: dict) -> str:
    """``data`` as JSON that every parser reads: a NaN or an infinity becomes ``null``, its key path listed.

    JSON has no NaN or Infinity (Python's ``json`` writes them, JavaScript's parsers refuse
    them); a value that is not finite is written as ``null`` and its path (``"result.min_clearance"``)
    goes in the top-level list ``"non_finite"``, so that it is not mistaken for an absent value.
    """
    paths: list[str] = []

    def clean(value: object, path: str) -> object:
        if isinstance(value, float) and not math.isfinite(value):
            paths.append(path)
            return None
        if isinstance(value, dict):
            return {key: clean(item, f"{path}.{key}" if path else str(key)) for key, item in value.items()}
        if isinstance(value, (list, tuple)):
            return [clean(item, f"{path}[{i}]") for i, item in enumerate(value)]
        return value

    cleaned = clean(data, "")
    if paths:
        cleaned["non_finite"] = paths
    return json.dumps(cleaned, indent=2, sort_keys=True, allow_nan=False) + "\n"


def write_atomically(path: Path, text: str) -> None:
    """``text`` to ``path`` through a temporary file and a rename: the file is whole, or as it was before."""
    tmp = path.with_name(path.name + ".tmp")
    try:
        tmp.write_text(text, encoding="utf-8")
        os.replace(tmp, path)
    finally:
        tmp.unlink(missing_ok=True)
