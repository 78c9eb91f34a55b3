"""Stability margin of the LOCKED loop at W, against the tissue stiffness.

Eq. 2 of the paper is a PI on the position of W. Around a mass, a PI alone is
not asymptotically stable (the characteristic polynomial m s^3 + k_p s + k_i
has no s^2 term), so the controller adds damping k_d on the velocity error.
This module linearises the real loop as it runs at 1 kHz and computes its
closed-loop poles exactly in discrete time:

* the plant: the arm's Cartesian inertia at W, Lambda = (J_W M^-1 J_W^T)^-1,
  the joint viscous friction seen at W, and the tissue stiffness K_env,
  discretised with a zero-order hold over one period (the torque is held
  between writes);
* the controller, step for step as src/control/supervisor.cpp runs it: the
  encoder difference, the first-order velocity low-pass, the integral update,
  then f = k_p e + k_i int(e) - k_d v_filtered.

Coulomb friction, the torque rate limit and quantization are left out (they
are nonlinear); the margins below are for the linear part, and
tests/python/test_stability.py checks them against the C++ simulation.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from . import _core as core
from .cli_args import float_in


def _expm(matrix: np.ndarray) -> np.ndarray:
    """Matrix exponential by scaling and squaring with a Taylor series (small matrices)."""
    norm = np.linalg.norm(matrix, 1)
    squarings = max(0, int(np.ceil(np.log2(norm))) + 1) if norm > 0.5 else 0
    scaled = matrix / (2.0**squarings)
    result = np.eye(matrix.shape[0])
    term = np.eye(matrix.shape[0])
    for k in range(1, 30):
        term = term @ scaled / k
        result = result + term
    for _ in range(squarings):
        result = result @ result
    return result


@dataclass
class LoopAnalysis:
    spectral_radius: float        # max |z| of the closed-loop poles (< 1: stable)
    min_damping_ratio: float      # of the poles mapped to s = ln(z) / T
    slowest_time_constant_s: float


@dataclass
class StabilityMargins:
    stiffness_range_n_m: tuple
    slowest: LoopAnalysis             # largest spectral radius over the range (the slowest decay)
    slowest_stiffness_n_m: float
    least_damped: LoopAnalysis        # smallest damping ratio over the range
    least_damped_stiffness_n_m: float
    gain_margin: float                # factor on (k_p, k_i, k_d), at every stiffness of the range, before instability
    max_stable_stiffness_n_m: float   # isotropic tissue stiffness at which the loop turns unstable (inf: none up to 1e7)
    cartesian_inertia_kg: np.ndarray  # eigenvalues of Lambda at the pose

    @property
    def stable(self) -> bool:
        return self.slowest.spectral_radius < 1.0


def cartesian_plant(model: core.ApolloModel, q_active, viscous_friction) -> tuple[np.ndarray, np.ndarray]:
    """Cartesian inertia Lambda and joint viscous friction seen at W, at q_active."""
    kinematics = core.Kinematics(model)
    M = kinematics.mass_matrix(q_active)
    J = kinematics.wrist_jacobian(q_active)
    inertia = np.linalg.inv(J @ np.linalg.solve(M, J.T))
    J_inv = np.linalg.inv(J)
    damping = J_inv.T @ np.diag(np.asarray(viscous_friction, float)) @ J_inv
    return inertia, damping


def closed_loop_matrix(inertia, plant_damping, tissue_stiffness, gains: core.WristImpedanceGains,
                       period: float, cutoff_hz: float, gain_scale: float = 1.0) -> np.ndarray:
    """One-period transition matrix of the linearised LOCKED loop.

    State (each block 3-vector, base frame, set-point at the origin):
    x_k, v_k (the plant just before tick k), x_{k-1} as the encoder saw it,
    the filtered velocity, and the integral of the error.
    """
    n = 3
    K = np.asarray(tissue_stiffness, float)
    if K.ndim == 0:
        K = float(K) * np.eye(n)
    inv_m = np.linalg.inv(inertia)
    # Continuous plant  d/dt [x; v] = A [x; v] + B f
    A = np.block([[np.zeros((n, n)), np.eye(n)], [-inv_m @ K, -inv_m @ plant_damping]])
    B = np.vstack([np.zeros((n, n)), inv_m])
    augmented = np.zeros((3 * n, 3 * n))
    augmented[: 2 * n, : 2 * n] = A
    augmented[: 2 * n, 2 * n:] = B
    phi = _expm(augmented * period)
    Ad, Bd = phi[: 2 * n, : 2 * n], phi[: 2 * n, 2 * n:]

    kp, ki, kd = (gain_scale * gains.stiffness_n_m, gain_scale * gains.integral_gain_n_m_s, gain_scale * gains.damping_n_s_m)
    alpha = 1.0 - np.exp(-2.0 * np.pi * cutoff_hz * period)
    T = period
    I3, Z3 = np.eye(n), np.zeros((n, n))
    # Controller at tick k, as the supervisor computes it:
    #   raw = (x_k - x_prev) / T ;  vf' = vf + alpha (raw - vf) ;  I' = I + (-x_k) T
    #   f = -kp x_k + ki I' - kd vf'
    # rows expressed in the state s = [x, v, x_prev, vf, I]
    vf_next = np.hstack([alpha / T * I3, Z3, -alpha / T * I3, (1 - alpha) * I3, Z3])
    integral_next = np.hstack([-T * I3, Z3, Z3, Z3, I3])
    force = -kp * np.hstack([I3, Z3, Z3, Z3, Z3]) + ki * integral_next - kd * vf_next
    plant_next = np.hstack([Ad, np.zeros((2 * n, 3 * n))]) + Bd @ force
    x_prev_next = np.hstack([I3, Z3, Z3, Z3, Z3])
    return np.vstack([plant_next, x_prev_next, vf_next, integral_next])


def analyse(matrix: np.ndarray, period: float) -> LoopAnalysis:
    poles = np.linalg.eigvals(matrix)
    radius = float(np.max(np.abs(poles)))
    # Poles at z = 0 (pure delays of the filter states) have no continuous counterpart.
    significant = poles[np.abs(poles) > 1e-9]
    s = np.log(significant.astype(complex)) / period
    damping = -s.real / np.maximum(np.abs(s), 1e-12)
    slowest = float(np.max(-1.0 / np.minimum(s.real, -1e-12))) if radius < 1 else float("inf")
    return LoopAnalysis(radius, float(np.min(damping)), slowest)


def _bisect_instability(is_stable, low: float, high: float, iterations: int = 60) -> float:
    """Largest value in [low, high] for which is_stable holds (is_stable(low) must be True)."""
    if is_stable(high):
        return float("inf")
    for _ in range(iterations):
        mid = 0.5 * (low + high)
        if is_stable(mid):
            low = mid
        else:
            high = mid
    return low


def locked_loop_margins(model: core.ApolloModel | None = None, config: core.ControllerConfig | None = None,
                        q_active=None, viscous_friction=None, stiffness_range=(0.0, 2000.0),
                        samples: int = 41) -> StabilityMargins:
    """Margins of the LOCKED loop at the pose q_active over an isotropic tissue stiffness range (N/m at W)."""
    model = model or core.ApolloModel()
    config = config or core.ControllerConfig()
    q_active = core.nominal_active_joints() if q_active is None else np.asarray(q_active, float)
    if viscous_friction is None:
        viscous_friction = core.SimBackendConfig().viscous_friction_nm_s_rad
    inertia, plant_damping = cartesian_plant(model, q_active, viscous_friction)
    period, cutoff, gains = config.period_s, config.velocity_filter_cutoff_hz, config.impedance

    def loop(stiffness: float, scale: float = 1.0) -> LoopAnalysis:
        return analyse(closed_loop_matrix(inertia, plant_damping, stiffness, gains, period, cutoff, scale), period)

    stiffnesses = np.linspace(stiffness_range[0], stiffness_range[1], samples)
    analyses = [loop(k) for k in stiffnesses]
    slowest = int(np.argmax([a.spectral_radius for a in analyses]))
    least_damped = int(np.argmin([a.min_damping_ratio for a in analyses]))

    def stable_everywhere(scale: float) -> bool:
        return all(loop(k, scale).spectral_radius < 1.0 for k in stiffnesses[:: max(1, samples // 8)])

    gain_margin = _bisect_instability(stable_everywhere, 1.0, 1e3) if stable_everywhere(1.0) else 0.0
    max_k = _bisect_instability(lambda k: loop(k).spectral_radius < 1.0, stiffness_range[0], 1e7)
    return StabilityMargins(
        stiffness_range_n_m=tuple(stiffness_range),
        slowest=analyses[slowest],
        slowest_stiffness_n_m=float(stiffnesses[slowest]),
        least_damped=analyses[least_damped],
        least_damped_stiffness_n_m=float(stiffnesses[least_damped]),
        gain_margin=gain_margin,
        max_stable_stiffness_n_m=max_k,
        cartesian_inertia_kg=np.linalg.eigvalsh(0.5 * (inertia + inertia.T)),
    )


def format_margins(m: StabilityMargins) -> str:
    beyond = ("no isotropic stiffness up to 1e7 N/m destabilises it" if np.isinf(m.max_stable_stiffness_n_m)
              else f"unstable beyond an isotropic tissue stiffness of {m.max_stable_stiffness_n_m:.0f} N/m")
    lines = [
        "LOCKED loop at W, linearised at 1 kHz (docs/control.md)",
        f"  Cartesian inertia at W (eigenvalues): {np.round(m.cartesian_inertia_kg, 3)} kg",
        f"  tissue stiffness range: {m.stiffness_range_n_m[0]:.0f} .. {m.stiffness_range_n_m[1]:.0f} N/m:"
        f" {'STABLE' if m.stable else 'UNSTABLE'} over the whole range",
        f"  slowest decay at {m.slowest_stiffness_n_m:.0f} N/m: spectral radius {m.slowest.spectral_radius:.6f},"
        f" time constant {m.slowest.slowest_time_constant_s:.2f} s (the integral fighting the tissue)",
        f"  least damped at {m.least_damped_stiffness_n_m:.0f} N/m: damping ratio {m.least_damped.min_damping_ratio:.3f}",
        f"  gain margin (k_p, k_i, k_d scaled together, whole range): x{m.gain_margin:.1f}",
        f"  {beyond}",
    ]
    return "\n".join(lines)


def _command(args) -> int:
    margins = locked_loop_margins(stiffness_range=(0.0, args.max_stiffness))
    print(format_margins(margins))
    return 0 if margins.stable else 1


def register(subparsers) -> None:
    parser = subparsers.add_parser("stability", help="stability margin of the LOCKED loop against tissue stiffness")
    parser.add_argument("--max-stiffness", type=float_in(0.0, 1e7, lo_open=True), default=2000.0,
                        help="upper end of the range, N/m at W, in (0, 1e7] (default 2000)")
    parser.set_defaults(func=_command)
