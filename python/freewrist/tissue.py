"""Helpers around the orifice simulator (the C++ ``TissueEnvironment``).

The tissue models themselves are C++ (``freewrist.TissueEnvironment``,
``RingElement``, ``PointContactElement``, ...); scenarios are built from data
files by :mod:`freewrist.scenarios`. This module adds what experiments need
around them: the interaction matrix J by finite differences expressed in the
insertion frame, the instantaneous centre of rotation, and ``PythonRing``, a
tissue element written in Python through the ``TissueElement`` trampoline (a
reference and an example: it mirrors ``RingElement`` with a linear law).

Frames: ``O_`` base, ``I_`` insertion frame (y along the probe, x and z
lateral). ``R_IO`` maps base vectors to the insertion frame.
"""

from __future__ import annotations

import numpy as np

from . import _core as core

__all__ = [
    "insertion_rotation",
    "interaction_matrix",
    "instantaneous_centre",
    "PythonRing",
    "ring_window",
]


def insertion_rotation(axis, up=(0.0, 0.0, 1.0)) -> np.ndarray:
    """R_IO (rows x_I, y_I, z_I in base coordinates) for a probe axis.

    The estimation area's InsertionFrame (C++): y_I = axis, z_I = ``up`` made
    orthogonal to it, x_I = y_I x z_I. At the nominal pose (probe along base
    +x) x_I = -y_O, y_I = x_O, z_I = z_O.
    """
    return np.array(core.InsertionFrame.from_probe_axis(np.asarray(axis, float), np.asarray(up, float)).R_IO)


def interaction_matrix(environment, W, axis, probe_length, R_IO=None, step=1e-5, t=0.0) -> np.ndarray:
    """J = dT/dW by central differences of the simulator's equilibrium tip.

    T(W) = W + L u*(W). For a TissueEnvironment the state is not changed (its
    equilibrium() is used). Returned in the insertion frame given by ``R_IO``
    (default: the insertion frame of ``axis``), I_J = R_IO O_J R_IO^T.
    Raises RuntimeError if a solve does not converge.
    """
    J, worst = core.interaction_matrix_fd(environment, W, axis, probe_length, step, t)
    if worst != core.EnvironmentStatus.OK:
        raise RuntimeError(f"interaction_matrix: an equilibrium solve returned {worst}")
    R = insertion_rotation(axis) if R_IO is None else np.asarray(R_IO, dtype=float)
    return R @ J @ R.T


# Below this |M|_F^2 (M = J_lat - I) the lateral J is the identity: W and the
# whole probe move alike and no finite rotation centre exists.
MIN_LATERAL_DEVIATION_SQ = 1e-9


def instantaneous_centre(I_J, W, axis, probe_length) -> np.ndarray:
    """The instantaneous centre of rotation for lateral motions of W.

    A point P(s) = W + s u of the probe moves with v_P = (I + (s/L)(J - I)) v_W
    laterally; the centre is the s whose lateral velocity is the least in the
    Frobenius sense: s = -L tr(M) / |M|_F^2, M = J_lat - I (x, z block of I_J).
    For J = diag(j, 1, j) it is the pivot of the lever arm, s = L / (1 - j).
    Batched: I_J (3, 3) or (N, 3, 3) (or (N, 9) rows), W and axis (3,) or (N, 3).
    Returns the point(s) in the base frame; NaN where the lateral J is the
    identity (|M|_F^2 < MIN_LATERAL_DEVIATION_SQ: no finite centre).
    """
    J = np.asarray(I_J, dtype=float)
    if J.ndim == 2 and J.shape[-1] == 9:
        J = J.reshape(-1, 3, 3)
    M = J[..., [0, 2], :][..., [0, 2]] - np.eye(2)
    norm_sq = np.sum(M * M, axis=(-2, -1))
    finite = norm_sq >= MIN_LATERAL_DEVIATION_SQ
    s = np.where(finite, -probe_length * (M[..., 0, 0] + M[..., 1, 1]) / np.where(finite, norm_sq, 1.0), np.nan)
    u = np.asarray(axis, dtype=float)
    u = u / np.linalg.norm(u, axis=-1, keepdims=True)
    return np.asarray(W, dtype=float) + np.asarray(s)[..., None] * u


def _smoothstep(x: float):
    """Quintic smoothstep S(x) and its first two derivatives (C2; 0 below 0, 1 above 1)."""
    if x <= 0.0:
        return 0.0, 0.0, 0.0
    if x >= 1.0:
        return 1.0, 0.0, 0.0
    y = 1.0 - x
    return x**3 * (10.0 - 15.0 * x + 6.0 * x * x), 30.0 * x * x * y * y, 60.0 * x * y * (1.0 - 2.0 * x)


def ring_window(s: float, length: float, fade: float):
    """The ring's contact window w(s) = S(s/l) S((L - s)/l) and its derivatives (as RingElement::window)."""
    Sa, dSa, d2Sa = _smoothstep(s / fade)
    Sb, dSb, d2Sb = _smoothstep((length - s) / fade)
    return Sa * Sb, (dSa * Sb - Sa * dSb) / fade, (d2Sa * Sb - 2.0 * dSa * dSb + Sa * d2Sb) / fade**2


class PythonRing(core.TissueElement):
    """An elastic ring written in Python (the trampoline path).

    Rest point A, stiffness K (3x3), acting on the probe point closest to A,
    the contact fading out within ``end_fade`` of either end of the probe:
    exactly the C++ RingElement with a linear law (no creep, no motion).
    Slow (~10 us per call): for experiments and as a template for new elements.
    """

    def __init__(self, rest_point, stiffness, end_fade=0.005):
        core.TissueElement.__init__(self)
        self.rest_point = np.asarray(rest_point, dtype=float).reshape(3)
        self.stiffness = np.asarray(stiffness, dtype=float).reshape(3, 3)
        self.end_fade = float(end_fade)

    def terms(self, W, axis, length):
        u = np.asarray(axis, dtype=float)
        r = self.rest_point - np.asarray(W, dtype=float)
        s = float(r @ u)
        w, dw, d2w = ring_window(s, length, self.end_fade)
        if w == 0.0:
            return 0.0, np.zeros(3), np.zeros((3, 3)), np.zeros(3), 0.0
        K = self.stiffness
        delta = s * u - r
        g = K @ delta
        E0 = 0.5 * float(delta @ g)
        Jd = np.outer(u, r) + s * np.eye(3)
        grad0 = Jd.T @ g
        hess0 = Jd.T @ K @ Jd + np.outer(r, g) + np.outer(g, r)
        grad_axis = w * grad0 + E0 * dw * r
        hess_axis = w * hess0 + dw * (np.outer(r, grad0) + np.outer(grad0, r)) + E0 * d2w * np.outer(r, r)
        grad_wrist = w * (g - u * (u @ g)) - E0 * dw * u
        return w * E0, grad_axis, hess_axis, grad_wrist, w * float(np.linalg.norm(g))
