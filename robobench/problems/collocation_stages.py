"""Stage structure of a collocation NLP (``ProblemDef.stages``): filled in the next step."""

from __future__ import annotations

from robobench.nlp import ProblemDef


def attach_stages(d: ProblemDef) -> None:
    """Placeholder: no stage structure yet."""
    return None
