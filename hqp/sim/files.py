"""Writing a run's files: a CSV streamed row by row, JSON that every parser reads, files written whole."""

from __future__ import annotations

import csv
import io
import json
import math
import os
import time
from collections.abc import Sequence
from pathlib import Path


class StreamingCsv:
    """A CSV file written as a run goes, whole steps at a time, at least every ``flush_every`` s of wall time.

    UTF-8, through the csv module: a field with a comma, a quote or a line break (a task
    or a state named so) is quoted, so that every row has the header's fields. The rows
    gather in memory and go to the file in one system call per flush, after a step's last
    row: a run stopped, or killed (``kill -9``), leaves a file of whole steps. A write
    that fails part way (a full disk) is cut back to the last whole step, and the error
    raised. Subclasses write their rows (:meth:`_row`) in ``__call__(trace)``, then call
    :meth:`_written_up_to`.
    """

    def __init__(self, path: Path, header: Sequence[str], *, flush_every: float = 1.0) -> None:
        self.path = path
        self._fd = os.open(path, os.O_WRONLY | os.O_CREAT | os.O_TRUNC, 0o644)
        self._kept = 0  # bytes in the file, every one of them whole steps
        self._buffer = io.StringIO()
        self._csv = csv.writer(self._buffer, lineterminator="\n")
        self._row = self._csv.writerow
        self._written = 0
        self._flush_every = flush_every
        self._last_flush = time.monotonic()
        self._row(header)
        self.flush()

    def _written_up_to(self, rows: int) -> None:
        self._written = rows
        now = time.monotonic()
        if now - self._last_flush >= self._flush_every:
            self.flush()
            self._last_flush = now

    def flush(self) -> None:
        """The rows gathered so far to the file (whole steps); on a failed write the file is cut back to them."""
        data = self._buffer.getvalue().encode("utf-8")
        self._buffer.seek(0)
        self._buffer.truncate()
        view = memoryview(data)
        try:
            while view:
                view = view[os.write(self._fd, view) :]
        except OSError as exc:
            os.ftruncate(self._fd, self._kept)  # the file ends on the last whole step it had
            exc.filename = exc.filename or str(self.path)
            raise
        self._kept += len(data)

    def close(self) -> None:
        if self._fd < 0:
            return
        try:
            self.flush()
        finally:
            os.close(self._fd)
            self._fd = -1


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
