"""Problem registry and the families that register into it."""

from robobench.problems.registry import (
    ParamSpec,
    ProblemSpec,
    build_problem,
    get_problem_spec,
    parse_problem_id,
    problem_names,
    register_problem,
)

__all__ = ["ParamSpec", "ProblemSpec", "build_problem", "get_problem_spec", "parse_problem_id",
           "problem_names", "register_problem"]
