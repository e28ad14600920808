"""Problem registry: ids like ``arm-ig:robot=panda`` or ``arm-two-walls:N=20,friction=noslip``.

A family module registers a builder with its declared parameters; the registry parses ids,
checks every parameter (unknown name, wrong type, out of range -> BadInput), fills defaults and
gives the canonical id (all parameters, sorted) that run keys are made of. Compiled NLPs are
cached per (canonical id, formulation) within a process: CasADi differentiation of a robot
model costs far more than a solve of a small IG problem.

Problems come from the built-in families (``FAMILY_MODULES``), from plugins (entry points of
group ``robobench.problems`` and plugin files, ``robobench/plugins.py``) and from problem
*sources*, ids of the form ``SOURCE:PATH`` read from a file (``nosbench:FILE.json``). A name
registered twice from two places is refused, naming both.

Each canonical id also has a *digest* (:func:`problem_digest`): a hash of what its builder
produced (serialized CasADi expressions, bounds, start, parameters), so that a run key covers
what was solved and an edited problem is never mistaken for a stored one.
"""

from __future__ import annotations

import functools
import importlib
import re
from collections.abc import Callable
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

from robobench.errors import BadInput, did_you_mean
from robobench.nlp import NLP, ProblemDef, compile_nlp

#: modules that register problems when imported
FAMILY_MODULES = (
    "robobench.problems.ig",
    "robobench.problems.classic",
    "robobench.problems.trajectory",
    "robobench.problems.contact",
    "robobench.problems.mpcc",
    "robobench.problems.quadruped_walk",
)

#: problem sources: ``SOURCE:PATH`` ids whose problem is read from a file, SOURCE ->
#: (family, "module:function" taking the resolved path and returning a ProblemDef)
SOURCES: dict[str, tuple[str, str]] = {
    "nosbench": ("mpcc", "robobench.problems.nosbench:load_definition"),
}


@dataclass(frozen=True)
class ParamSpec:
    """A problem parameter: type, default, allowed values or range, and what it means."""

    type: type
    default: Any
    doc: str = ""
    choices: tuple[Any, ...] | None = None
    low: float | None = None
    high: float | None = None

    def convert(self, problem: str, name: str, raw: Any) -> Any:
        try:
            if self.type is bool and isinstance(raw, str):
                if raw.lower() not in ("0", "1", "true", "false"):
                    raise ValueError
                value = raw.lower() in ("1", "true")
            elif self.type is int and isinstance(raw, str):
                value = int(raw)
            else:
                value = self.type(raw)
        except (TypeError, ValueError):
            raise BadInput(f"problem {problem!r}: parameter {name!r} expects "
                           f"{self.type.__name__}, got {raw!r}") from None
        if self.choices is not None and value not in self.choices:
            raise BadInput(f"problem {problem!r}: parameter {name}={raw!r} not in "
                           f"{{{', '.join(map(str, self.choices))}}}"
                           f"{did_you_mean(str(raw), map(str, self.choices))}")
        if self.low is not None and value < self.low or self.high is not None and value > self.high:
            raise BadInput(f"problem {problem!r}: parameter {name}={raw!r} out of range "
                           f"[{self.low}, {self.high}]")
        return value


@dataclass(frozen=True)
class ProblemSpec:
    name: str
    family: str
    builder: Callable[..., ProblemDef]
    params: dict[str, ParamSpec] = field(default_factory=dict)
    doc: str = ""
    #: what kind of problem this is, for readers of the store (PROBLEM_TAGS)
    tags: tuple[str, ...] = ()
    #: where the builder is defined (FILE:QUALNAME), or the file a source problem is read from
    source: str = ""


#: the tags the built-in problems and report sections use, and what each promises. The report
#: finds the problems of a section by tag (docs/extending.md), so a new problem joins a
#: section by declaring one; a plugin may use a tag of its own for a section of its own
PROBLEM_TAGS: dict[str, str] = {
    "posture": "a solution is a robot posture (x holds the configuration): drawn in 3D",
    "trajectory": "a solution is an arm motion by collocation (ProblemDef.info['robot'] and "
                  "the collocation layout): end-effector path, contact forces, stick figures",
    "contact": "contacts modelled as complementarity pairs on a robot",
    "locomotion": "a legged robot travels by collocation with contacts it chooses (gait "
                  "metrics, gait diagram; ProblemDef.info['locomotion'])",
    "mpcc-test-set": "a classic MPCC test problem (MacMPEC and the like)",
    "same-optimum": "smooth, with one optimum every solver should reach (validation, C7)",
    "scaling": "its runs at several collocation sizes N are compared against N",
    "unattained-infimum": "f_best is an infimum no feasible point attains (mpcc-dempe)",
}


_PROBLEMS: dict[str, ProblemSpec] = {}
_loaded = False


def register_problem(name: str, family: str, params: dict[str, ParamSpec] | None = None,
                     tags: tuple[str, ...] = ()
                     ) -> Callable[[Callable[..., ProblemDef]], Callable[..., ProblemDef]]:
    """Decorator: register ``builder(**params) -> ProblemDef`` under ``name``.

    ``tags`` (PROBLEM_TAGS lists the built-in ones) say what kind of problem it is, so that
    readers such as the report pick its runs by kind rather than by a list of names.

    A name that is already registered by another builder is a BadInput naming both (a plugin
    never silently replaces a built-in problem, nor two plugins each other).
    """
    from robobench.plugins import source_of

    if ":" in name or "," in name or "=" in name or not name.strip():
        raise BadInput(f"problem name {name!r}: a name has no ':', ',' or '=' (they separate "
                       "parameters in problem ids)")
    if name in SOURCES:
        raise BadInput(f"problem name {name!r} is the problem source {name}:PATH")
    bad = [t for t in tags if not re.fullmatch(r"[a-z0-9][a-z0-9-]*", t)]
    if bad:
        raise BadInput(f"problem {name!r}: tag(s) {bad} are not lower-case words joined by "
                       f"hyphens")

    def deco(builder: Callable[..., ProblemDef]) -> Callable[..., ProblemDef]:
        _load_families()  # a clash with a built-in problem is reported here, not later
        doc = (builder.__doc__ or "").strip().splitlines()
        source = source_of(builder)
        old = _PROBLEMS.get(name)
        if old is not None and old.source != source:
            raise BadInput(f"problem {name!r} is registered twice: by {old.source} and by "
                           f"{source}; rename one of them")
        _PROBLEMS[name] = ProblemSpec(name, family, builder, dict(params or {}),
                                      doc[0] if doc else "", tuple(tags), source)
        return builder

    return deco


def _load_families() -> None:
    """Import the built-in family modules, then the installed problem plugins (once)."""
    global _loaded
    if _loaded:
        return
    _loaded = True
    for mod in FAMILY_MODULES:
        importlib.import_module(mod)
    from robobench.plugins import load_problem_entry_points

    load_problem_entry_points()


def problem_names() -> list[str]:
    _load_families()
    return sorted(_PROBLEMS)


def problem_tags(name: str) -> tuple[str, ...]:
    """The tags of a registered problem name; () for a name the registry does not know (a
    store outlives renamed problems, and holds problems of plugins not loaded here)."""
    _load_families()
    spec = _PROBLEMS.get(name)
    return spec.tags if spec is not None else ()


def problems_with_tag(tag: str) -> list[str]:
    """Registered problem names carrying ``tag``, in registration order (family modules in
    FAMILY_MODULES order, then problems in their module's order)."""
    _load_families()
    return [name for name, spec in _PROBLEMS.items() if tag in spec.tags]


def get_problem_spec(name: str) -> ProblemSpec:
    _load_families()
    if name not in _PROBLEMS:
        raise BadInput(f"unknown problem {name!r}{did_you_mean(name, _PROBLEMS)}")
    return _PROBLEMS[name]


def _source_spec(source: str, path_text: str) -> tuple[ProblemSpec, dict[str, Any], str]:
    """``nosbench:PATH``: the spec of a problem read from a file (canonical id: the resolved
    path, so the same file named two ways is one problem)."""
    if not path_text.strip():
        raise BadInput(f"problem source {source!r} needs a file: {source}:PATH")
    path = Path(path_text.strip()).expanduser()
    if not path.is_file():
        raise BadInput(f"{source}: no such file {path_text.strip()!r}")
    path = path.resolve()
    family, target = SOURCES[source]
    mod, _, fn = target.partition(":")
    loader = getattr(importlib.import_module(mod), fn)
    canon = f"{source}:{path}"
    spec = ProblemSpec(canon, family, functools.partial(loader, path), {},
                       f"{source} file {path.name}", source=str(path))
    return spec, {}, canon


def parse_problem_id(problem_id: str) -> tuple[ProblemSpec, dict[str, Any], str]:
    """``'name:k=v,k=v'`` -> (spec, all parameters with defaults, canonical id); a source id
    ``nosbench:PATH`` -> (spec reading that file, {}, ``nosbench:RESOLVED_PATH``)."""
    name, _, rest = problem_id.strip().partition(":")
    if name in SOURCES:
        return _source_spec(name, rest)
    spec = get_problem_spec(name)
    given: dict[str, str] = {}
    if rest:
        for item in rest.split(","):
            k, eq, v = item.partition("=")
            k = k.strip()
            if not eq or not k:
                raise BadInput(f"problem {name!r}: parameter {item!r} is not of the form k=v")
            if k not in spec.params:
                raise BadInput(f"problem {name!r} has no parameter {k!r}"
                               f"{did_you_mean(k, spec.params)}; it takes: "
                               f"{', '.join(spec.params) or 'none'}")
            given[k] = v.strip()
    params = {k: s.default for k, s in spec.params.items()}
    for k, v in given.items():
        params[k] = spec.params[k].convert(name, k, v)
    canon = name + (":" + ",".join(f"{k}={params[k]}" for k in sorted(params)) if params else "")
    return spec, params, canon


def build_problem(problem_id: str, formulation: str = "product-eq") -> NLP:
    """The compiled NLP for a problem id (cached per canonical id and formulation)."""
    spec, params, canon = parse_problem_id(problem_id)
    try:
        from robobench.nlp import parse_formulation

        parse_formulation(formulation)
    except ValueError as exc:
        raise BadInput(str(exc)) from None
    return _compiled(canon, formulation).copy()


def problem_definition(problem_id: str) -> ProblemDef:
    """The ProblemDef of a problem id (built once per process and shared: do not modify it)."""
    return _definition(parse_problem_id(problem_id)[2])


def problem_digest(problem_id: str) -> str:
    """Hash of what the problem's builder produces (robobench.problems.digest): part of the
    run key, so that editing a problem under the same id makes new runs."""
    return _digest(parse_problem_id(problem_id)[2])


@functools.lru_cache(maxsize=64)
def _definition(canon: str) -> ProblemDef:
    spec, params, _ = parse_problem_id(canon)
    definition = spec.builder(**params)
    if not isinstance(definition, ProblemDef):
        raise BadInput(f"problem {canon!r}: its builder ({spec.source}) returned "
                       f"{type(definition).__name__}, not a robobench.nlp.ProblemDef")
    definition.params = dict(params)
    definition.name = canon
    definition.family = spec.family
    return definition


@functools.lru_cache(maxsize=256)
def _digest(canon: str) -> str:
    from robobench.problems.digest import definition_digest

    return definition_digest(_definition(canon))


@functools.lru_cache(maxsize=64)
def _compiled(canon: str, formulation: str) -> NLP:
    return compile_nlp(_definition(canon), formulation)
