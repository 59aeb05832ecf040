"""Names in mission files: the suggestion for a misspelt one."""

from __future__ import annotations

import difflib


def near(word: str, choices: list[str]) -> str:
    """``"; did you mean 'x'?"`` for the closest of ``choices`` to ``word``, or ``""``."""
    others = [c for c in choices if c != str(word)]  # a key valid elsewhere is no suggestion for itself
    close = difflib.get_close_matches(str(word), others, n=1, cutoff=0.6)
    return f"; did you mean {close[0]!r}?" if close else ""
