"""The environment: every capture in env/*.json and the versions recorded in the runs."""

from __future__ import annotations

import json

import pandas as pd

from robobench.report import html as H
from robobench.report.context import ReportContext
from robobench.report.registry import register_section

_ENV_FIRST = ("date", "time", "git", "commit", "host", "cpu", "processor", "machine",
              "platform", "python", "blas", "lapack", "thread", "version")


def _flatten(d: object, prefix: str = "") -> dict[str, str]:
    if isinstance(d, dict):
        out: dict[str, str] = {}
        for k, v in d.items():
            out.update(_flatten(v, f"{prefix}{k}."))
        return out
    text = d if isinstance(d, str) else json.dumps(d, default=str)
    return {prefix.rstrip("."): text}


def section_environment(ctx: ReportContext) -> str | None:
    """Versions and machine of every environment capture, and versions recorded per run."""
    envs = ctx.store.environments()
    body = ""
    if envs:
        flat = {eid: _flatten(e) for eid, e in envs.items()}
        keys = sorted({k for f in flat.values() for k in f},
                      key=lambda k: (next((i for i, w in enumerate(_ENV_FIRST)
                                           if w in k.lower()), len(_ENV_FIRST)), k))
        counts = ctx.runs["env_id"].value_counts()
        table = pd.DataFrame({"key": ["runs", *keys]})
        for eid, f in flat.items():
            table[eid] = [str(int(counts.get(eid, 0))), *[f.get(k, "") for k in keys]]
        body += ctx.table(table, "Environment captures (one column per capture id; 'runs': "
                          "runs that reference it).", csv_name="environment")
    else:
        body += H.nodata("No environment captures in the store (env/*.json).")
    cols = [c for c in ("solver", "solver_version", "library_version", "robobench_version",
                        "git_commit", "host", "threads") if c in ctx.runs]
    if cols:
        r = ctx.runs[cols].astype(object).where(ctx.runs[cols].notna(), "").astype(str)
        versions = r.value_counts().rename("runs").reset_index().sort_values(cols)
        body += ctx.table(versions, "Versions recorded in the runs themselves.")
    return body


register_section("environment", section_environment, title="Environment", order=1000)
