"""Robot models (Pinocchio) and their kinematics as CasADi expressions.

Three robots, the study's, and a floating-base HyQ for locomotion:

- ``lwr4``: KUKA LWR 4+, 7 revolute joints, from ``problems/data/lwr4.urdf``, a URDF written by
  hand from the published Denavit-Hartenberg table (Gaz, Flacco, De Luca, ICRA 2014: base to
  shoulder 0.3105 m, upper arm 0.4 m, forearm 0.39 m, wrist to flange 0.078 m) and KUKA's joint
  limits (+-170 deg for A1/A3/A5/A7, +-120 deg for A2/A4/A6), with plausible masses and
  inertias (see the comment at the top of the URDF). Tool frame ``lwr_ee`` (the flange);
  reference posture ``default`` of ``lwr4.srdf``.
- ``panda``: Franka Emika Panda from example-robot-data, the two finger joints locked with
  ``pinocchio.buildReducedModel`` at the SRDF's ``default`` opening, so 7 DoF. Tool frame
  ``panda_hand_tcp`` (the tool centre point between the fingertips, 0.1034 m beyond the hand
  flange), the frame the SRDF names as end effector; reference posture: SRDF ``default``.
- ``hyq``: the HyQ quadruped from example-robot-data (``hyq_no_sensors.urdf``) with a 3-DoF
  translation base (``pinocchio.JointModelTranslation``; the trunk does not rotate), so
  q = [base x, y, z, 12 leg joints] (nq = 15, legs in Pinocchio's order LF, LH, RF, RH).
  Feet frames ``lf_foot``, ``rf_foot``, ``lh_foot``, ``rh_foot`` (listed LF, RF, LH, RH).
  Reference posture: the SRDF's ``standing`` joints, with the base height recomputed so that
  the feet touch the ground z = 0 (the SRDF's 0.5775 m leaves them 1e-5 m below it). The base
  translation has no limits in the URDF; robobench uses the box
  ``[q_ref - HYQ_BASE_HALF_WIDTH, q_ref + HYQ_BASE_HALF_WIDTH]`` in x and y and
  ``HYQ_BASE_Z`` = [0.2, 1.0] m in z, wide enough for any stance of the legs (0.35 m + 0.35 m)
  and finite so that random starts can be drawn uniformly.
- ``hyq-float``: the same HyQ with a floating base for locomotion: the root joint is a Pinocchio
  ``JointModelComposite`` of a translation followed by ``JointModelSphericalZYX``, so
  q = [base x, y, z, yaw, pitch, roll, 12 leg joints] (nq = nv = 18) with R = Rz Ry Rx. Every
  sub-joint is a vector space, so Pinocchio's velocity is q̇ itself (v = dq/dt), which makes
  ``pinocchio.computeCentroidalMomentum(model, data, q, q̇)`` directly comparable with the
  symbolic momentum of :mod:`robobench.problems.centroidal`. The Euler angles are singular only
  at pitch = +-pi/2; the limits ``HYQ_FLOAT_ANGLES`` (yaw +-pi/2, pitch and roll +-pi/4) keep
  every posture a walking robot needs and stay far from it. Reference posture: ``standing``
  with a level trunk, feet on the ground.

Why our own forward kinematics: the Pinocchio build used here has no CasADi bindings
(``pinocchio.casadi``), and the problems need symbolic kinematics so that CasADi derives exact
sparse Jacobians and Hessians. :func:`forward_kinematics` walks the model tree (joint placements,
joint motions, frame placements) and builds SX expressions; the tests compare them, and their
Jacobians, with Pinocchio's numeric algorithms to 1e-10. Placement constants within 1e-10 of 0 or
+-1 are rounded to those values: URDFs write pi/2 with 11 digits (HyQ: 1.57079632679, off by
4.9e-12), which leaves cosines of 5e-12 that CasADi cannot simplify away. Rounding them nearly
halves HyQ's expression graphs (compile and evaluation time, Hessian fill-in) and moves frames by
a few 1e-12 m, far below the tests' 1e-10.

The centre of mass follows Pinocchio's ``centerOfMass``: bodies fixed to the world (the arms'
base link, attached to the universe joint) do not move and are left out, as is their mass from
:attr:`Robot.mass` (= ``pinocchio.computeTotalMass``).

Example data: example-robot-data 6 ships no Python loader; its files are found through the
installed distribution's file list (``cmeel.prefix/share/example-robot-data/robots/...``).
"""

from __future__ import annotations

import functools
import importlib.metadata
import re
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import casadi as ca
import numpy as np
import pinocchio as pin

#: robots :func:`load_robot` knows
ROBOTS = ("lwr4", "panda", "hyq", "hyq-float")
#: folder of the hand-written models shipped with robobench
DATA_DIR = Path(__file__).resolve().with_name("data")
#: HyQ base translation box: x, y within q_ref +- this half-width (m)
HYQ_BASE_HALF_WIDTH = 0.5
#: HyQ base height range (m)
HYQ_BASE_Z = (0.2, 1.0)
#: hyq-float base orientation limits (rad), ZYX Euler angles (yaw, pitch, roll): far from the
#: pitch singularity at +-pi/2, wider than any walking posture
HYQ_FLOAT_ANGLES = (np.pi / 2, np.pi / 4, np.pi / 4)
#: HyQ foot frames in the order LF, RF, LH, RH
HYQ_FEET = ("lf_foot", "rf_foot", "lh_foot", "rh_foot")
#: the arms' tool frames
TOOL_FRAMES = {"lwr4": "lwr_ee", "panda": "panda_hand_tcp"}

_SNAP = 1e-10


class RobotDataMissing(FileNotFoundError):
    """A robot description file is missing (example-robot-data not installed, or incomplete)."""


# --------------------------------------------------------------------------------------------
# files
# --------------------------------------------------------------------------------------------
def example_robot_data_file(relpath: str) -> Path:
    """Path of ``robots/<relpath>`` in the installed example-robot-data distribution.

    example-robot-data >= 6 installs its models as cmeel data files
    (``site-packages/cmeel.prefix/share/example-robot-data/robots/...``) without a Python
    loader, so the file is looked up in the distribution's RECORD.
    """
    try:
        dist = importlib.metadata.distribution("example-robot-data")
    except importlib.metadata.PackageNotFoundError:
        raise RobotDataMissing(
            "the robot models need the 'example-robot-data' package "
            "(pip install example-robot-data)") from None
    suffix = "example-robot-data/robots/" + relpath.strip("/")
    for f in dist.files or ():
        if str(f).replace("\\", "/").endswith(suffix):
            path = Path(str(dist.locate_file(f)))
            if path.is_file():
                return path
    raise RobotDataMissing(
        f"example-robot-data {dist.version} has no file robots/{relpath} "
        f"(looked for '*{suffix}' in its installed files); reinstall example-robot-data")


def _data_file(name: str) -> Path:
    path = DATA_DIR / name
    if not path.is_file():
        raise RobotDataMissing(f"robobench data file {path} is missing (broken installation?)")
    return path


# --------------------------------------------------------------------------------------------
# the robot record
# --------------------------------------------------------------------------------------------
@dataclass(eq=False)
class Robot:
    """A robot model with its reference posture, finite limits and CasADi kinematics.

    Shared between problems (:func:`load_robot` is cached), so its arrays are read-only and its
    CasADi Functions are built once, on first request. Calling a Function on SX symbols inlines
    its expressions, so problems get exact derivatives through the kinematics.
    """

    name: str
    model: pin.Model
    nq: int
    q_ref: np.ndarray
    lower: np.ndarray
    upper: np.ndarray
    end_effector: str
    feet: tuple[str, ...]
    mass: float
    _cache: dict[str, Any] = field(default_factory=dict, init=False, repr=False)

    # ------------------------------------------------------------------ symbolic tree
    def _tree(self) -> tuple[ca.SX, list[tuple[ca.SX, ca.SX]]]:
        if "tree" not in self._cache:
            self._cache["tree"] = forward_kinematics(self.model)
        return self._cache["tree"]

    def _frame_pose(self, frame: str) -> tuple[ca.SX, ca.SX]:
        fid = self.frame_id(frame)
        q, poses = self._tree()
        f = self.model.frames[fid]
        R, p = poses[f.parentJoint]
        return _compose(R, p, f.placement)

    def frame_id(self, frame: str) -> int:
        """Pinocchio index of a frame; ValueError naming the model's frames if unknown."""
        if not self.model.existFrame(frame):
            names = ", ".join(f.name for f in self.model.frames)
            raise ValueError(f"robot {self.name!r} has no frame {frame!r}; frames: {names}")
        return int(self.model.getFrameId(frame))

    def _function(self, key: str, build: Any) -> ca.Function:
        if key not in self._cache:
            q, _ = self._tree()
            outs = build()
            self._cache[key] = ca.Function(_ident(f"{self.name}_{key}"), [q],
                                           [ca.densify(o) for o in outs], ["q"], ["out"])
        return self._cache[key]

    # ------------------------------------------------------------------ public kinematics
    def frame_position(self, frame: str) -> ca.Function:
        """q -> world position (3x1) of ``frame``."""
        return self._function(f"p_{frame}", lambda: [self._frame_pose(frame)[1]])

    def frame_rotation(self, frame: str) -> ca.Function:
        """q -> world orientation (3x3) of ``frame`` (columns: the frame's axes in the world)."""
        return self._function(f"R_{frame}", lambda: [self._frame_pose(frame)[0]])

    def com(self) -> ca.Function:
        """q -> centre of mass (3x1) of the moving bodies, as ``pinocchio.centerOfMass``."""

        def build() -> list[ca.SX]:
            _, poses = self._tree()
            acc = ca.SX.zeros(3, 1)
            total = 0.0
            for i in range(1, self.model.njoints):
                Y = self.model.inertias[i]
                if Y.mass == 0.0:
                    continue
                R, p = poses[i]
                acc = acc + Y.mass * (p + ca.mtimes(R, _const(Y.lever).reshape((3, 1))))
                total += Y.mass
            if total <= 0.0:
                raise ValueError(f"robot {self.name!r} has no moving mass")
            return [acc / total]

        return self._function("com", build)

    def centroidal_momentum(self) -> ca.Function:
        """(q, q̇) -> h_G (6x1): linear momentum m ċ, then the angular momentum about the centre
        of mass in world axes, as ``pinocchio.computeCentroidalMomentum`` (``data.hg``) for a
        model whose velocity is q̇ (every robot here: revolute, prismatic, translation and ZYX
        joints are vector spaces).

        Per moving body i with mass m_i, centre c_i = p_i + R_i l_i and rotational inertia I_i
        (body axes, about c_i): h_lin = Σ m_i ċ_i and
        h_ang = Σ m_i (c_i - c) × ċ_i + R_i I_i R_iᵀ ω_i, with ω_i = vee(Ṙ_i R_iᵀ) and the
        time derivatives Ṙ_i, ċ_i = jtimes(·, q, q̇) of the symbolic kinematics. This is
        Σ_i X_i* I_i v_i of Pinocchio's centroidal map A_G(q) q̇, written out."""
        if "hg" not in self._cache:
            q, poses = self._tree()
            v = ca.SX.sym("v", self.nq)
            bodies = []
            for i in range(1, self.model.njoints):
                Y = self.model.inertias[i]
                if Y.mass == 0.0:
                    continue
                R, p = poses[i]
                c_i = p + ca.mtimes(R, _const(Y.lever).reshape((3, 1)))
                bodies.append((Y, R, c_i))
            total = sum(Y.mass for Y, _, _ in bodies)
            com = sum((Y.mass * c_i for Y, _, c_i in bodies), ca.SX.zeros(3, 1)) / total
            lin, ang = ca.SX.zeros(3, 1), ca.SX.zeros(3, 1)
            for Y, R, c_i in bodies:
                cd = ca.jtimes(c_i, q, v)
                Rd = ca.reshape(ca.jtimes(ca.reshape(R, 9, 1), q, v), 3, 3)
                W = ca.mtimes(Rd, R.T)  # skew(ω) in world axes
                omega = ca.vertcat(W[2, 1], W[0, 2], W[1, 0])
                Iw = ca.mtimes(ca.mtimes(R, ca.DM(np.asarray(Y.inertia))), R.T)
                lin = lin + Y.mass * cd
                ang = ang + Y.mass * ca.cross(c_i - com, cd) + ca.mtimes(Iw, omega)
            self._cache["hg"] = ca.Function(_ident(f"{self.name}_hg"), [q, v],
                                            [ca.densify(ca.vertcat(lin, ang))],
                                            ["q", "v"], ["hg"])
        return self._cache["hg"]

    def joint_positions(self) -> ca.Function:
        """q -> 3 x K stick-figure points: column i < njoints is the origin of Pinocchio joint i
        (column 0, the universe, is the world origin; for hyq column 1 is the base), followed by
        the tool frame of an arm (K = njoints + 1) or the four feet of hyq (K = njoints + 4).
        :meth:`stick_segments` gives the pairs of columns to join."""

        def build() -> list[ca.SX]:
            _, poses = self._tree()
            cols = [p for _, p in poses] + [self._frame_pose(t)[1] for t in self._tips()]
            return [ca.horzcat(*[ca.densify(c) for c in cols])]

        return self._function("joint_positions", build)

    def stick_segments(self) -> list[tuple[int, int]]:
        """Pairs of :meth:`joint_positions` columns forming the stick figure (parent, child).
        For hyq the segment from the world origin to the base is left out."""
        segs = [(int(self.model.parents[i]), i) for i in range(1, self.model.njoints)]
        if self.feet:
            segs = [s for s in segs if s[0] != 0]
        for k, tip in enumerate(self._tips()):
            parent = int(self.model.frames[self.frame_id(tip)].parentJoint)
            segs.append((parent, self.model.njoints + k))
        return segs

    def _tips(self) -> tuple[str, ...]:
        return self.feet if self.feet else (self.end_effector,)

    # ------------------------------------------------------------------ numeric helpers
    def random_configuration(self, seed: int, margin: float = 0.0) -> np.ndarray:
        """Uniform in [lower, upper], shrunk by ``margin`` times the range on each side."""
        rng = np.random.default_rng(np.random.SeedSequence([int(seed), 0x2083]))
        lo = self.lower + margin * (self.upper - self.lower)
        hi = self.upper - margin * (self.upper - self.lower)
        return lo + (hi - lo) * rng.random(self.nq)


# --------------------------------------------------------------------------------------------
# kinematics over the Pinocchio tree
# --------------------------------------------------------------------------------------------
_AXES = {"X": 0, "Y": 1, "Z": 2}


def _ident(name: str) -> str:
    return re.sub(r"\W", "_", name)


def _const(a: Any) -> np.ndarray:
    """A placement constant with values within 1e-10 of 0 or +-1 rounded to them (see module
    docstring: keeps expressions small, errors far below test tolerances)."""
    v = np.array(a, dtype=float)
    v[np.abs(v) < _SNAP] = 0.0
    near_one = np.abs(np.abs(v) - 1.0) < _SNAP
    v[near_one] = np.sign(v[near_one])
    return v


def _mat(rows: list[list[Any]]) -> ca.SX:
    return ca.vertcat(*[ca.horzcat(*r) for r in rows])


def _axis_rotation(axis: np.ndarray, angle: ca.SX) -> ca.SX:
    """Rotation by ``angle`` about the unit ``axis``: c I + s [a]x + (1 - c) a a'
    (Pinocchio's convention for revolute joints); exact zeros of ``axis`` stay structural."""
    c, s = ca.cos(angle), ca.sin(angle)
    x, y, z = (float(t) for t in axis)
    one_c = 1 - c
    return _mat([
        [c + one_c * x * x, one_c * x * y - s * z, one_c * x * z + s * y],
        [one_c * x * y + s * z, c + one_c * y * y, one_c * y * z - s * x],
        [one_c * x * z - s * y, one_c * y * z + s * x, c + one_c * z * z],
    ])


def _elementary_rotation(k: int, angle: ca.SX) -> ca.SX:
    c, s = ca.cos(angle), ca.sin(angle)
    if k == 0:
        return _mat([[1, 0, 0], [0, c, -s], [0, s, c]])
    if k == 1:
        return _mat([[c, 0, s], [0, 1, 0], [-s, 0, c]])
    return _mat([[c, -s, 0], [s, c, 0], [0, 0, 1]])


def joint_motion(jmodel: Any, q: ca.SX) -> tuple[ca.SX | None, ca.SX | None]:
    """(R, p) of a joint's motion ``jdata.M`` as SX (None = identity / zero).

    Handles the joint types of robobench's models: revolute about x/y/z (RX/RY/RZ) or an
    arbitrary axis (RevoluteUnaligned), prismatic along x/y/z or an axis, and the 3-D
    translation used as HyQ's base. Other types raise NotImplementedError rather than
    silently producing wrong kinematics.
    """
    kind = jmodel.shortname()
    i = int(jmodel.idx_q)
    if kind.startswith("JointModelR") and kind[-1] in _AXES and len(kind) == len("JointModelRX"):
        return _elementary_rotation(_AXES[kind[-1]], q[i]), None
    if kind == "JointModelRevoluteUnaligned":
        axis = _const(jmodel.extract().axis)
        return _axis_rotation(axis / np.linalg.norm(axis), q[i]), None
    if kind.startswith("JointModelP") and kind[-1] in _AXES and len(kind) == len("JointModelPX"):
        p = [0, 0, 0]
        p[_AXES[kind[-1]]] = q[i]
        return None, ca.vertcat(*p)
    if kind == "JointModelPrismaticUnaligned":
        axis = _const(jmodel.extract().axis)
        return None, ca.DM(axis / np.linalg.norm(axis)) * q[i]
    if kind == "JointModelTranslation":
        return None, q[i:i + 3]
    if kind == "JointModelSphericalZYX":  # Pinocchio: R = Rz(q0) Ry(q1) Rx(q2)
        R = ca.mtimes(ca.mtimes(_elementary_rotation(2, q[i]), _elementary_rotation(1, q[i + 1])),
                      _elementary_rotation(0, q[i + 2]))
        return R, None
    if kind == "JointModelComposite":
        return _composite_motion(jmodel.extract(), q)
    raise NotImplementedError(f"joint type {kind} is not supported by robobench's CasADi "
                              "kinematics")


def _composite_motion(jc: Any, q: ca.SX) -> tuple[ca.SX, ca.SX]:
    """(R, p) of a composite joint: the product of its sub-joints' placements and motions, in
    order (Pinocchio's JointModelComposite); hyq-float's base is translation then ZYX angles."""
    R: ca.SX = ca.SX.eye(3)
    p: ca.SX = ca.SX(3, 1)
    for sub, M in zip(jc.joints, jc.jointPlacements, strict=True):
        R, p = _compose(R, p, M)
        Rj, pj = joint_motion(sub, q)
        if pj is not None:
            p = p + ca.mtimes(R, pj)
        if Rj is not None:
            R = ca.mtimes(R, Rj)
    return R, p


def _compose(R: ca.SX, p: ca.SX, M: pin.SE3) -> tuple[ca.SX, ca.SX]:
    """(R, p) * M for a constant placement M."""
    Rm = ca.sparsify(ca.DM(_const(M.rotation)))
    pm = ca.sparsify(ca.DM(_const(M.translation).reshape((3, 1))))
    return ca.mtimes(R, Rm), p + ca.mtimes(R, pm)


def forward_kinematics(model: pin.Model) -> tuple[ca.SX, list[tuple[ca.SX, ca.SX]]]:
    """SX symbol q and the world placements (R, p) of every joint, universe first.

    Recursion over the tree as in Pinocchio: oMi = oM_parent(i) * jointPlacement_i * M_i(q).
    """
    q = ca.SX.sym("q", model.nq)
    poses: list[tuple[ca.SX, ca.SX]] = [(ca.SX.eye(3), ca.SX(3, 1))]
    for i in range(1, model.njoints):
        R0, p0 = poses[int(model.parents[i])]
        R, p = _compose(R0, p0, model.jointPlacements[i])
        Rj, pj = joint_motion(model.joints[i], q)
        if pj is not None:
            p = p + ca.mtimes(R, pj)
        if Rj is not None:
            R = ca.mtimes(R, Rj)
        poses.append((R, p))
    return q, poses


# --------------------------------------------------------------------------------------------
# loading
# --------------------------------------------------------------------------------------------
def _reference(model: pin.Model, srdf: Path, posture: str) -> np.ndarray:
    pin.loadReferenceConfigurations(model, str(srdf), False)
    if posture not in model.referenceConfigurations:
        raise RobotDataMissing(f"{srdf} has no group_state {posture!r}")
    return np.array(model.referenceConfigurations[posture], dtype=float)


def _map_configuration(src: pin.Model, q_src: np.ndarray, dst: pin.Model) -> np.ndarray:
    """Copy the 1-DoF joint values of ``q_src`` (model ``src``) into a configuration of ``dst``,
    matching joints by name (used after locking joints and for HyQ's free-flyer SRDF)."""
    q = pin.neutral(dst)
    for j in range(1, dst.njoints):
        name = dst.names[j]
        jd = dst.joints[j]
        if not src.existJointName(name):
            continue
        js = src.joints[src.getJointId(name)]
        if js.nq == jd.nq:
            q[jd.idx_q:jd.idx_q + jd.nq] = q_src[js.idx_q:js.idx_q + js.nq]
    return q


def _load_lwr4() -> tuple[pin.Model, np.ndarray, np.ndarray, np.ndarray]:
    model = pin.buildModelFromUrdf(str(_data_file("lwr4.urdf")))
    q_ref = _reference(model, _data_file("lwr4.srdf"), "default")
    return model, q_ref, model.lowerPositionLimit.copy(), model.upperPositionLimit.copy()


def _load_panda() -> tuple[pin.Model, np.ndarray, np.ndarray, np.ndarray]:
    full = pin.buildModelFromUrdf(str(example_robot_data_file(
        "panda_description/urdf/panda.urdf")))
    q_full = _reference(full, example_robot_data_file("panda_description/srdf/panda.srdf"),
                        "default")
    fingers = [j for j in range(1, full.njoints) if "finger" in full.names[j]]
    # panda_finger_joint2 mirrors joint1 (a mimic joint in the original description) and is
    # absent from the SRDF: lock both at the SRDF's opening
    opening = q_full[full.joints[fingers[0]].idx_q]
    for j in fingers:
        q_full[full.joints[j].idx_q] = opening
    model = pin.buildReducedModel(full, fingers, q_full)
    q_ref = _map_configuration(full, q_full, model)
    return model, q_ref, model.lowerPositionLimit.copy(), model.upperPositionLimit.copy()


def _load_hyq(floating: bool = False) -> tuple[pin.Model, np.ndarray, np.ndarray, np.ndarray]:
    """HyQ with a translating base (``hyq``) or, ``floating``, a composite base joint of a
    translation followed by Pinocchio's ZYX Euler angles (``hyq-float``)."""
    urdf = str(example_robot_data_file("hyq_description/robots/hyq_no_sensors.urdf"))
    srdf = example_robot_data_file("hyq_description/srdf/hyq.srdf")
    root: Any = pin.JointModelTranslation()
    if floating:
        root = pin.JointModelComposite(2)
        root.addJoint(pin.JointModelTranslation())
        root.addJoint(pin.JointModelSphericalZYX())
    model = pin.buildModelFromUrdf(urdf, root)
    # the SRDF's postures are written for a free-flyer base: read them on a free-flyer model,
    # then keep the base translation (first 3 entries) and the joints (matched by name)
    ff = pin.buildModelFromUrdf(urdf, pin.JointModelFreeFlyer())
    q_ff = _reference(ff, srdf, "standing")
    if not np.allclose(q_ff[3:7], [0, 0, 0, 1]):
        raise ValueError("HyQ 'standing' posture has a rotated base; a translation base "
                         "cannot represent it")
    q_ref = _map_configuration(ff, q_ff, model)
    base = model.joints[model.getJointId("root_joint")].idx_q
    q_ref[base:base + 3] = q_ff[:3]
    if floating:
        q_ref[base + 3:base + 6] = 0.0  # level trunk
    # put the feet on the ground z = 0 (they are level in 'standing')
    data = model.createData()
    pin.framesForwardKinematics(model, data, q_ref)
    z = np.array([data.oMf[model.getFrameId(f)].translation[2] for f in HYQ_FEET])
    if np.ptp(z) > 1e-6:
        raise ValueError(f"HyQ 'standing' feet are not level: heights {z}")
    q_ref[base + 2] -= float(np.mean(z))
    lower = model.lowerPositionLimit.copy()
    upper = model.upperPositionLimit.copy()
    lower[base:base + 2] = q_ref[base:base + 2] - HYQ_BASE_HALF_WIDTH
    upper[base:base + 2] = q_ref[base:base + 2] + HYQ_BASE_HALF_WIDTH
    lower[base + 2], upper[base + 2] = HYQ_BASE_Z
    if floating:
        upper[base + 3:base + 6] = HYQ_FLOAT_ANGLES
        lower[base + 3:base + 6] = -np.asarray(HYQ_FLOAT_ANGLES)
    # keep the model consistent with the documented box (pinocchio.randomConfiguration etc.)
    model.lowerPositionLimit = lower.copy()
    model.upperPositionLimit = upper.copy()
    return model, q_ref, lower, upper


_LOADERS = {"lwr4": _load_lwr4, "panda": _load_panda, "hyq": _load_hyq,
            "hyq-float": functools.partial(_load_hyq, floating=True)}


@functools.lru_cache(maxsize=8)  # four robots
def load_robot(name: str) -> Robot:
    """The robot ``name`` (one of :data:`ROBOTS`), loaded once per process."""
    if name not in _LOADERS:
        raise ValueError(f"unknown robot {name!r}; known: {', '.join(ROBOTS)}")
    model, q_ref, lower, upper = _LOADERS[name]()
    if not (np.all(np.isfinite(lower)) and np.all(np.isfinite(upper))):
        raise ValueError(f"robot {name!r} has infinite position limits")
    if np.any(q_ref < lower) or np.any(q_ref > upper):
        raise ValueError(f"robot {name!r}: reference posture outside the limits")
    for a in (q_ref, lower, upper):
        a.setflags(write=False)
    feet = HYQ_FEET if name.startswith("hyq") else ()
    robot = Robot(name=name, model=model, nq=int(model.nq), q_ref=q_ref, lower=lower,
                  upper=upper, end_effector=TOOL_FRAMES.get(name, ""), feet=feet,
                  mass=float(pin.computeTotalMass(model)))
    for frame in robot._tips():
        robot.frame_id(frame)  # fail here, not in a problem builder, if a frame is missing
    return robot
