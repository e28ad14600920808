"""Gait metrics on hand-made trajectories (robobench/problems/gait.py)."""

from __future__ import annotations

import numpy as np

from robobench.problems import gait

P = 40
T = np.linspace(0.0, 1.0, P)


def _trot(slip: float = 0.0, sink: float = 0.0) -> tuple[np.ndarray, ...]:
    """Diagonal pairs alternate: LF+RH swing in the first half, RF+LH in the second, each swing
    a 5 cm arc; feet advance 0.3 m during their swing. ``slip`` drags LF by that much during
    its second stance, ``sink`` pushes RH that far below the ground in stance."""
    h = np.zeros((P, 4))
    xy = np.zeros((P, 4, 2))
    f = np.zeros((P, 4, 3))
    first = (T > 0.1) & (T < 0.45)
    second = (T > 0.55) & (T < 0.9)
    for i, sw in ((0, first), (3, first), (1, second), (2, second)):
        s = np.where(sw)[0]
        h[s, i] = 0.05 * np.sin(np.pi * (np.arange(s.size) + 1) / (s.size + 1))
        xy[s[-1] + 1:, i, 0] = 0.3
        xy[s, i, 0] = np.linspace(0, 0.3, s.size)
        f[~sw, i, 2] = 0.5
    if slip:
        after = T >= 0.45
        xy[after, 0, 0] += np.linspace(0.0, slip, after.sum())
    if sink:
        h[~first, 3] = -sink
    return h, xy, f


def test_known_trot_is_a_trot_gait() -> None:
    m = gait.gait_metrics(T, *_trot(), mu=0.7)
    assert m["gait_class"] == "trot"
    assert m["lift_offs"] == [1, 1, 1, 1]
    assert min(m["clearance"]) > 0.045
    assert m["slip"] < 1e-12 and m["penetration"] == 0.0
    assert m["gait_ok"] and gait.is_gait(m, solved=True) and not gait.is_gait(m, solved=False)
    assert m["footfall_order"].split("-")[:2] in (["LF", "RH"], ["RH", "LF"])
    assert all(0.5 < dfac < 0.8 for dfac in m["duty_factor"])


def test_slipping_foot_is_not_a_gait() -> None:
    m = gait.gait_metrics(T, *_trot(slip=0.02), mu=0.7)
    assert abs(m["slip_per_foot"][0] - 0.02) < 1e-9
    assert m["slip"] > gait.GAIT_SLIP and not m["gait_ok"]
    assert m["steps_ok"]


def test_penetrating_foot_is_not_a_gait() -> None:
    m = gait.gait_metrics(T, *_trot(sink=5e-4), mu=0.7)
    assert abs(m["penetration"] - 5e-4) < 1e-12
    assert not m["gait_ok"]


def test_classification_walk_pace_bound_none() -> None:
    quarter = {leg: [(0.25 * k, 0.25 * k + 0.2)] for k, leg in enumerate(("LH", "LF", "RH", "RF"))}
    assert gait.classify(quarter) == "walk"
    assert gait.classify({"LF": [(0, .4)], "LH": [(0, .4)], "RF": [(.5, .9)], "RH": [(.5, .9)]}
                         ) == "pace"
    assert gait.classify({"LF": [(0, .4)], "RF": [(0, .4)], "LH": [(.5, .9)], "RH": [(.5, .9)]}
                         ) == "bound"
    assert gait.classify({"LF": [(0, .4)], "RF": [(0, .4)], "LH": [(0, .4)], "RH": [(.5, .9)]}
                         ) == "none"
    assert gait.classify({"LF": [], "RF": [(0, .4)], "LH": [(0, .4)], "RH": [(.5, .9)]}) == "none"


def test_friction_and_complementarity_residuals() -> None:
    h, xy, f = _trot()
    f[5, 1, 0] = 0.5  # RF in stance carries 0.5 normal: |f_x| = 0.5 <= 0.7 * 0.5 fails by 0.15
    h[3, 2] = 1e-3 * 0.5  # LH half a millimetre up while loaded
    m = gait.gait_metrics(T, h, xy, f, mu=0.7)
    assert abs(m["friction_violation"] - 0.15) < 1e-12
    assert abs(m["complementarity"] - 5e-4) < 1e-12


def test_millimetre_hops_are_lift_offs_but_no_gait_class() -> None:
    h, xy, f = _trot()
    h = np.where(h > 0, 0.003, h)  # every swing only 3 mm high
    m = gait.gait_metrics(T, h, xy, f, mu=0.7)
    assert m["lift_offs"] == [1, 1, 1, 1] and m["gait_class"] == "none"
    assert not m["steps_ok"] and not m["gait_ok"] and m["footfall_order"] == ""


def test_a_swing_wrapping_round_a_gait_cycle_is_one_lift_off() -> None:
    """On a gait cycle (periodic) LF's swing from 0.95 s to the end and from 0 to 0.05 s is one
    lift-off; on a walk from rest it is two."""
    h, xy, f = _trot()
    wrap = (T < 0.05) | (T > 0.95)
    h[wrap, 0] = 0.03
    f[wrap, 0, 2] = 0.0
    assert gait.gait_metrics(T, h, xy, f, mu=0.7)["lift_offs"] == [3, 1, 1, 1]
    m = gait.gait_metrics(T, h, xy, f, mu=0.7, periodic=True)
    assert m["lift_offs"] == [2, 1, 1, 1]
    assert len(m["swings"]["LF"]) == 3  # the parts stay on [0, T]
