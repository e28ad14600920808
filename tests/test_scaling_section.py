"""report/sections/scaling.py: the medians per N, with the evaluation floor (eval_time)."""

from __future__ import annotations

import math

import numpy as np
import pandas as pd

from robobench.report.sections.scaling import _fit_slope, linear_solve_iterations, scaling_table


def test_scaling_table_eval_floor_and_share() -> None:
    df = pd.DataFrame({
        "base": ["arm-reach"] * 4, "formulation": ["product-eq"] * 4,
        "config": ["casadi-fatrop"] * 4, "N": [10, 10, 100, 100],
        "solved": [True, True, True, False], "wall_time": [1.0, 3.0, 10.0, 50.0],
        "iters": [10.0, 10.0, 20.0, 20.0], "eval_time": [0.5, 0.5, 2.0, np.nan]})
    tab = scaling_table(df).set_index("N")
    assert tab.loc[10, "eval_time"] == 0.5
    assert math.isclose(tab.loc[10, "eval_share"], np.median([0.5, 0.5 / 3.0]))
    assert tab.loc[100, "eval_time"] == 2.0 and tab.loc[100, "eval_share"] == 0.2
    assert tab.loc[100, "wall_time"] == 10.0  # the solved run only


def test_scaling_table_without_eval_time() -> None:
    df = pd.DataFrame({"base": ["b"], "formulation": ["f"], "config": ["c"], "N": [10],
                       "solved": [True], "wall_time": [1.0], "iters": [5.0],
                       "eval_time": [np.nan]})
    tab = scaling_table(df)
    assert math.isnan(tab["eval_time"].iloc[0]) and math.isnan(tab["eval_share"].iloc[0])


def test_fit_slope_of_a_power_law() -> None:
    ns = np.array([10.0, 100.0, 1000.0])
    assert math.isclose(_fit_slope(ns, 3.0 * ns**1.5), 1.5)


def test_al_iterations_count_its_kkt_newton_steps() -> None:
    """Every linear solve is an iteration: the AL's inner iterations plus its KKT Newton
    steps (from solver_specific); others keep their own count; no count is NaN."""
    df = pd.DataFrame({
        "inner_iterations": [10, 10, 0, 0],
        "iterations": [3, 3, 7, 0],
        "solver_specific": ['{"kkt_newton_steps": 4}', "not json", "", None]})
    got = linear_solve_iterations(df)
    assert got[:3].tolist() == [14.0, 10.0, 7.0]
    assert np.isnan(got[3])
