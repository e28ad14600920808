"""The built-in sections of the report, one module each.

Importing this package registers every cross-study section (registry.register_section) in its
place on the page; the per-study block (study.py) and the overview are called by build.py
directly. A module of another package adds a section the same way: define ``fn(ctx)`` and call
``robobench.report.register_section`` when it is imported (docs/report.md).
"""

from robobench.report.sections import (  # noqa: F401  (imported to register their sections)
    claims,
    environment,
    inner,
    locomotion,
    mpcc,
    robots,
    scaling,
    trajectories,
    validation,
    warm_start,
    warm_strategy,
)
