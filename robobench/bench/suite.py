"""Studies as TOML files: load, validate and expand into run specifications.

A suite file (robobench/bench/suites/NAME.toml, or any path) has top-level keys
``description``, ``timeout`` (seconds per run), ``include`` (other suites), ``plugins`` (plugin
files defining problems or solvers, paths relative to the suite file) and a list of
``[[group]]`` tables. A group is either a plain grid::

    [[group]]
    problems = ["arm-ig", "quadruped-ig:robot=hyq", "nosbench:files/*.json"]
    solvers = ["ipopt", "al[inner=lbfgsb]"]
    start = "random"          # or "reference"
    seeds = 5                 # 0..4, or an explicit list
    formulations = ["product-eq"]
    options = { max_iter = 500 }   # applied to every solver of the group

or a warm-start study (``kind = "warmstart"``): each problem is solved once from its reference
start by ``reference``, then every solver is started from that stored solution on the cost
disturbed by each ``disturbances`` value (or ``logspace = [a, b, n]``) for each seed. Every
key, solver, option and problem parameter is checked before anything runs.

Problem names may be globs (``mpcc-*``); source ids take file globs, relative to the suite
file (``nosbench:DIR/*.json``: every matching file, sorted).
"""

from __future__ import annotations

import glob
from dataclasses import dataclass, field
from importlib import resources
from pathlib import Path
from typing import Any

import numpy as np
import tomllib

from robobench.bench.spec import MPCC_HOMOTOPY, STARTS, RunSpec, parse_solver_string
from robobench.errors import BadInput, did_you_mean
from robobench.nlp import parse_formulation
from robobench.problems import parse_problem_id
from robobench.solvers import get_solver

TOP_KEYS = {"description", "timeout", "include", "plugins", "group"}
GROUP_KEYS = {"kind", "problems", "solvers", "start", "seeds", "formulations", "options",
              "reference", "disturbances", "logspace", "timeout", "name"}


@dataclass
class Suite:
    name: str
    description: str
    specs: list[RunSpec] = field(default_factory=list)


def suite_dir() -> Path:
    return Path(str(resources.files("robobench.bench") / "suites"))


def suite_names() -> list[str]:
    return sorted(p.stem for p in suite_dir().glob("*.toml"))


def resolve_suite_path(name: str) -> Path:
    p = Path(name)
    if p.suffix == ".toml":
        if not p.exists():
            raise BadInput(f"suite file {name!r} does not exist")
        return p
    path = suite_dir() / f"{name}.toml"
    if not path.exists():
        raise BadInput(f"unknown suite {name!r}{did_you_mean(name, suite_names())}; "
                       f"known: {', '.join(suite_names())}")
    return path


def _check_keys(where: str, got: dict[str, Any], allowed: set[str]) -> None:
    for k in got:
        if k not in allowed:
            raise BadInput(f"{where}: unknown key {k!r}{did_you_mean(k, allowed)}")


def _typed(where: str, key: str, value: Any, typ: type | tuple[type, ...]) -> Any:
    if not isinstance(value, typ) or isinstance(value, bool) and typ in (int, float):
        names = typ.__name__ if isinstance(typ, type) else "/".join(t.__name__ for t in typ)
        raise BadInput(f"{where}: {key!r} must be {names}, got {value!r}")
    return value


def _str_list(where: str, key: str, value: Any) -> list[str]:
    if isinstance(value, str):
        value = [value]
    _typed(where, key, value, list)
    for v in value:
        _typed(where, key, v, str)
    return list(value)


def _seeds(where: str, value: Any) -> list[int]:
    if isinstance(value, int) and not isinstance(value, bool):
        if value < 1:
            raise BadInput(f"{where}: 'seeds' must be >= 1")
        return list(range(value))
    _typed(where, "seeds", value, list)
    return [int(_typed(where, "seeds", v, int)) for v in value]


def solver_spec(text: str, extra: dict[str, Any] | None = None) -> tuple[str, dict[str, Any]]:
    """Parse and validate ``name[k=v]`` (+ extra options): unknown names/options -> BadInput."""
    name, opts = parse_solver_string(text)
    cls = get_solver(name)
    merged: dict[str, Any] = {**(extra or {}), **opts}
    cls.check_options(merged)  # validates; we store the user's (converted) values only
    specs = cls.all_options()
    return name, {k: specs[k].convert(k, v) for k, v in merged.items()}


def check_formulation(text: str) -> str:
    if text == MPCC_HOMOTOPY:
        return text
    try:
        parse_formulation(text)
    except ValueError as exc:
        raise BadInput(str(exc)) from None
    return text


def _source_ids(where: str, name: str, base: Path | None) -> list[str] | None:
    """``nosbench:DIR/*.json`` -> one id per matching file (relative to ``base``, the suite's
    directory), or None when ``name`` is not a problem-source id."""
    from robobench.problems.registry import SOURCES

    source, sep, pattern = name.partition(":")
    if not sep or source not in SOURCES:
        return None
    path = Path(pattern).expanduser()
    if not path.is_absolute() and base is not None:
        path = base / path
    if not any(c in pattern for c in "*?["):
        return [f"{source}:{path}"]
    hits = sorted(glob.glob(str(path)))
    if not hits:
        raise BadInput(f"{where}: no file matches {name!r}")
    return [f"{source}:{h}" for h in hits]


def check_pairs_for(formulation: str, problems: list[str]) -> None:
    """``run --mpcc F`` on a problem without complementarity pairs would change nothing but
    the run key (the same problem solved again under a new name): BadInput instead."""
    from robobench.problems.registry import problem_definition

    if formulation == "product-eq":
        return
    plain = [p.partition(":")[0] for p in problems
             if (d := problem_definition(p)).comp_G is None or d.comp_G.numel() == 0]
    if plain:
        names = ", ".join(plain[:3]) + (" ..." if len(plain) > 3 else "")
        raise BadInput(f"--mpcc {formulation}: {names} has no complementarity pairs "
                       "(drop --mpcc, or run it separately)")


def expand_globs(where: str, names: list[str], base: Path | None = None) -> list[str]:
    """``mpcc-*`` -> every registered problem whose name matches (parameters not allowed);
    ``nosbench:DIR/*.json`` -> every matching file, relative to ``base``."""
    import fnmatch

    from robobench.problems import problem_names

    out: list[str] = []
    for name in names:
        files = _source_ids(where, name, base)
        if files is not None:
            out += files
        elif any(c in name for c in "*?["):
            hits = fnmatch.filter(problem_names(), name)
            if not hits:
                raise BadInput(f"{where}: no problem matches {name!r}")
            out += hits
        else:
            out.append(name)
    return out


def filter_specs(specs: list[RunSpec], solvers: tuple[str, ...] = (),
                 problems: tuple[str, ...] = ()) -> list[RunSpec]:
    """Keep the runs of the given solvers / problem globs, plus the stored-solution runs they
    warm-start from (a warm run without its reference cannot start). A glob matches the
    problem's name (``mpcc-*``) or its canonical id with every parameter (``*N=500*``)."""
    import fnmatch

    for name in solvers:
        get_solver(name)  # unknown names are bad input, not an empty study
    keep = [s for s in specs
            if (not solvers or s.solver in solvers)
            and (not problems or any(fnmatch.fnmatch(s.problem.partition(":")[0], g)
                                     or fnmatch.fnmatch(s.problem, g) for g in problems))]
    if not keep:
        raise BadInput("the filters select no run of this suite")
    needed = {s.warm_from for s in keep if s.warm_from}
    refs = [s for s in specs if s.key in needed and s not in keep]
    return refs + keep


def load_suite(name: str, _seen: tuple[str, ...] = ()) -> Suite:
    path = resolve_suite_path(name)
    if path.stem in _seen:
        raise BadInput(f"suite {name!r} includes itself")
    try:
        data = tomllib.loads(path.read_text())
    except tomllib.TOMLDecodeError as exc:
        raise BadInput(f"suite {path.name}: malformed TOML: {exc}") from None
    where = f"suite {path.stem}"
    _check_keys(where, data, TOP_KEYS)
    from robobench.plugins import load_file

    for plugin in _str_list(where, "plugins", data.get("plugins", [])):
        plugin_path = Path(plugin).expanduser()
        load_file(plugin_path if plugin_path.is_absolute() else path.parent / plugin_path)
    timeout = float(_typed(where, "timeout", data.get("timeout", 120.0), (int, float)))
    suite = Suite(path.stem, str(data.get("description", "")))
    for inc in _str_list(where, "include", data.get("include", [])):
        suite.specs += load_suite(inc, _seen + (path.stem,)).specs
    groups = data.get("group", [])
    _typed(where, "group", groups, list)
    for i, group in enumerate(groups):
        suite.specs += expand_group(f"{where} group {i + 1}", path.stem, group, timeout,
                                    path.parent)
    if not suite.specs:
        raise BadInput(f"{where} has no runs")
    return suite


def expand_group(where: str, study: str, group: dict[str, Any], timeout: float,
                 base: Path | None = None) -> list[RunSpec]:
    _typed(where, "group", group, dict)
    _check_keys(where, group, GROUP_KEYS)
    kind = group.get("kind", "grid")
    if kind not in ("grid", "warmstart"):
        raise BadInput(f"{where}: kind must be 'grid' or 'warmstart', got {kind!r}")
    for req in ("problems", "solvers"):
        if req not in group:
            raise BadInput(f"{where}: missing key {req!r}")
    problems = [parse_problem_id(p)[2]
                for p in expand_globs(where, _str_list(where, "problems", group["problems"]),
                                      base)]
    extra = group.get("options", {})
    _typed(where, "options", extra, dict)
    solvers = [solver_spec(s, extra) for s in _str_list(where, "solvers", group["solvers"])]
    forms = [check_formulation(f) for f in
             _str_list(where, "formulations", group.get("formulations", ["product-eq"]))]
    seeds = _seeds(where, group.get("seeds", 1))
    tmo = float(_typed(where, "timeout", group.get("timeout", timeout), (int, float)))
    specs: list[RunSpec] = []
    if kind == "grid":
        start = _typed(where, "start", group.get("start", "random"), str)
        if start not in ("reference", "random"):
            raise BadInput(f"{where}: start must be one of {', '.join(STARTS[:2])}; "
                           f"got {start!r}{did_you_mean(start, STARTS)}")
        seed_list = [0] if start == "reference" else seeds
        for prob in problems:
            for form in forms:
                for sname, opts in solvers:
                    for seed in seed_list:
                        specs.append(RunSpec(study, prob, sname, opts, form, start, seed,
                                             timeout=tmo))
        return specs
    if "disturbances" in group and "logspace" in group:
        raise BadInput(f"{where}: give 'disturbances' or 'logspace', not both")
    if "logspace" in group:
        ls = group["logspace"]
        _typed(where, "logspace", ls, list)
        if len(ls) != 3:
            raise BadInput(f"{where}: logspace must be [low_exponent, high_exponent, count]")
        ds = [float(v) for v in np.logspace(float(ls[0]), float(ls[1]), int(ls[2]))]
    else:
        ds = [float(_typed(where, "disturbances", d, (int, float)))
              for d in group.get("disturbances", [])]
    if not ds:
        raise BadInput(f"{where}: a warmstart group needs 'disturbances' or 'logspace'")
    ref_name, ref_opts = solver_spec(_typed(where, "reference",
                                            group.get("reference", "casadi-ipopt"), str))
    for prob in problems:
        for form in forms:
            ref = RunSpec(study, prob, ref_name, ref_opts, form, "reference", 0, timeout=tmo)
            specs.append(ref)
            for sname, opts in solvers:
                for d in ds:
                    for seed in seeds:
                        specs.append(RunSpec(study, prob, sname, opts, form, "warm", seed, d,
                                             warm_from=ref.key, timeout=tmo, phase=1))
    return specs
