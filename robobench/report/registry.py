"""The registry of cross-study report sections: name, function, title, place on the page.

Built-in sections (robobench/report/sections/) and other modules register here with
:func:`register_section`; build.py draws them in ``order``. This module imports nothing of the
report so that a section module can import it without a cycle.
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass
from typing import TYPE_CHECKING

if TYPE_CHECKING:
    from robobench.report.context import ReportContext

#: a section renders the context into an HTML fragment; None or "" means "no data"
SectionFn = Callable[["ReportContext"], "str | None"]


@dataclass
class Section:
    name: str
    fn: SectionFn
    title: str
    order: float


_SECTIONS: dict[str, Section] = {}


def register_section(name: str, fn: SectionFn, *, title: str | None = None,
                     order: float | None = None) -> None:
    """Add (or replace) a cross-study section of the report.

    ``fn(ctx)`` returns an HTML fragment built with the context's helpers (``ctx.figure``,
    ``ctx.table``, ``ctx.note``) or None when it has nothing to show. Registering an existing
    name replaces its function and keeps its title and place unless given. Default order 500
    puts a new section after the built-in ones (150-255) and before the environment (1000).
    """
    old = _SECTIONS.get(name)
    _SECTIONS[name] = Section(
        name, fn, title or (old.title if old else name.replace("-", " ").capitalize()),
        order if order is not None else (old.order if old else 500.0))


def registered_sections() -> list[str]:
    """Names of the registered sections, in page order."""
    return [s.name for s in sorted(_SECTIONS.values(), key=lambda s: (s.order, s.name))]


def get_section(name: str) -> Section:
    return _SECTIONS[name]
