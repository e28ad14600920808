"""The digest of a problem definition: what a run key records of the problem that was solved.

A problem id names a builder and its parameters, not what the builder produces: editing a
problem module (or a plugin file, or a NOSBENCH file) changes the problem under the same id.
The digest hashes what the solver will see before transcription (the formulation is part of
the run key on its own):

- the expressions: one CasADi Function ``(x, p) -> (f, g, G, H)`` serialized
  (``Function.serialize``; checked deterministic across processes for the built-in problems:
  the same definition built twice gives the same text, so the digest is stable from one
  command to the next);
- every array the NLP is compiled from: bounds on x and g, the start x0, p0, the random-start
  box, the disturbance indices and scale, and f_best.

Not covered: the names of figures' variable blocks and ``info`` (plot data, not the problem).
Cost: one serialization per canonical id and process (cached by the registry), e.g. 0.01 s
for arm-two-walls:N=10 and 1.4 s for cartpole-swingup:N=2000 (28 MB of text), against 22 s
to build that definition.
"""

from __future__ import annotations

import hashlib

import casadi as ca
import numpy as np

from robobench.nlp import ProblemDef

#: digest length in hex characters (64 bits: collisions are not a practical concern)
DIGEST_CHARS = 16


def _vec(sym: type, expr: ca.SX | ca.MX | None) -> ca.SX | ca.MX:
    return sym(0, 1) if expr is None or expr.numel() == 0 else expr


def definition_digest(d: ProblemDef) -> str:
    """Hex digest of the definition's expressions and arrays (see module docstring)."""
    h = hashlib.sha256()
    sym = type(d.x)
    inputs = [d.x, _vec(sym, d.p)]
    outputs = [d.f, _vec(sym, d.g), _vec(sym, d.comp_G), _vec(sym, d.comp_H)]
    h.update(ca.Function("definition", inputs, outputs).serialize().encode())
    for name in ("lbx", "ubx", "lbg", "ubg", "x0", "p0", "start_lb", "start_ub", "disturb_idx"):
        value = getattr(d, name)
        h.update(name.encode())
        if value is not None:
            h.update(np.asarray(value, dtype=float).reshape(-1).tobytes())
    h.update(repr((d.disturb_scale, d.f_best, d.robot)).encode())
    return h.hexdigest()[:DIGEST_CHARS]
