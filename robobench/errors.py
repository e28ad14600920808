"""Error types shared by every layer (problems, solvers, bench, report, CLI).

They live here, in no layer of their own, so that a problem module never has to import the
solvers package to raise a user-facing error (the data flow is one way: problems -> solvers ->
bench -> report; see DESIGN.md).
"""

from __future__ import annotations

import difflib
from collections.abc import Iterable


class BadInput(ValueError):
    """A user-facing input error: the CLI prints its message on one line and exits with 2."""


def did_you_mean(word: str, choices: Iterable[str]) -> str:
    """`` (did you mean 'x'?)`` for the closest of ``choices``, or an empty string."""
    close = difflib.get_close_matches(word, list(choices), n=1, cutoff=0.5)
    return f" (did you mean {close[0]!r}?)" if close else ""
