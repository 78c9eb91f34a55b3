"""Comanipulation protocols: the clinician's movements of the paper, simulated.

The clinician is a compliant hand (HandGuidedEnvironment, C++) pulling the
wrist centre W along a planned path while the robot is in FREE mode, so the
tissue alone decides the probe's orientation. The session runs in C++; the
joints are recorded every 10 ms from the simulated encoders, and W and T are
computed from them by the robot's own kinematics, exactly as the robot records.

- movement 1 (paper §3.3, free space): perpendicular translations of W with
  direction reversals, the probe orientation held constant by the user;
- movement 2 (paper §3.3, phantom): a gynecological sweep of the inserted probe.

Every path is seeded and reproducible. Paths are planned in the insertion
frame at the start (y along the probe, x and z lateral) and applied in the base
frame.
"""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np

from . import _core as core

RECORD_PERIOD_S = 0.01  # the estimator's rate, 100 Hz (docs/control.md)


def minimum_jerk(start, end, duration: float, period: float) -> np.ndarray:
    """Samples (every period, end included) of a minimum-jerk segment from start to end."""
    start, end = np.asarray(start, float), np.asarray(end, float)
    n = max(1, int(round(duration / period)))
    s = np.linspace(0.0, 1.0, n + 1)[1:, None]
    return start + (end - start) * (10 * s**3 - 15 * s**4 + 6 * s**5)


@dataclass
class PlannedPath:
    """A hand path for W in the insertion frame, relative to W at the start (metres)."""

    I_points: np.ndarray      # (N, 3)
    period_s: float
    description: str

    @property
    def duration_s(self) -> float:
        return (len(self.I_points) - 1) * self.period_s


def _chain(waypoints, speeds, pauses, period) -> np.ndarray:
    points = [np.asarray(waypoints[0], float)[None, :]]
    current = np.asarray(waypoints[0], float)
    for target, speed, pause in zip(waypoints[1:], speeds, pauses):
        target = np.asarray(target, float)
        distance = np.linalg.norm(target - current)
        # A minimum-jerk segment peaks at 1.875 x its mean speed.
        duration = max(0.3, 1.875 * distance / speed) if distance > 0 else pause
        points.append(minimum_jerk(current, target, duration, period))
        if pause > 0:
            points.append(np.repeat(target[None, :], int(round(pause / period)), axis=0))
        current = target
    return np.vstack(points)


def movement_1_path(seed: int = 1, amplitude_m=(0.010, 0.020), speed_m_s=(0.030, 0.050),
                    period_s: float = 0.001) -> PlannedPath:
    """Perpendicular translations with direction reversals (x, then z, then y), seeded."""
    rng = np.random.default_rng(seed)
    waypoints = [np.zeros(3)]
    for axis in (0, 2, 1):  # lateral x, lateral z, then along the probe
        for _ in range(2):
            a = rng.uniform(*amplitude_m)
            if axis == 1:
                a *= 0.5  # in and out of the patient: smaller
            for sign in (+1.0, -1.0):  # out and back: a direction reversal each
                p = np.zeros(3)
                p[axis] = sign * a
                waypoints.append(p)
            waypoints.append(np.zeros(3))
    n = len(waypoints) - 1
    speeds = rng.uniform(*speed_m_s, size=n)
    pauses = rng.uniform(0.1, 0.4, size=n)
    return PlannedPath(_chain(waypoints, speeds, pauses, period_s), period_s,
                       "movement 1: perpendicular translations with reversals (x, z, y)")


def movement_2_path(seed: int = 2, sweep_m=(0.015, 0.025), speed_m_s=(0.020, 0.040),
                    period_s: float = 0.001) -> PlannedPath:
    """A gynecological sweep: lateral sweeps of W, a circle, small in/out, seeded."""
    rng = np.random.default_rng(seed)
    ax, az = rng.uniform(*sweep_m), rng.uniform(*sweep_m)
    depth = rng.uniform(0.003, 0.008)
    waypoints = [np.zeros(3), [ax, 0, 0], [-ax, 0, 0], [0, 0, 0], [0, 0, az], [0, 0, -az], [0, 0, 0]]
    # a circular sweep, slightly deeper
    radius = 0.8 * min(ax, az)
    for angle in np.linspace(0, 2 * np.pi, 13):
        waypoints.append([radius * np.cos(angle), depth, radius * np.sin(angle)])
    waypoints += [[0, depth, 0], [0, -depth, 0], [0, 0, 0]]
    n = len(waypoints) - 1
    speeds = rng.uniform(*speed_m_s, size=n)
    pauses = np.where(rng.uniform(size=n) < 0.3, rng.uniform(0.2, 0.6, size=n), 0.0)
    return PlannedPath(_chain(waypoints, speeds, pauses, period_s), period_s,
                       "movement 2: gynecological sweep (lateral x, lateral z, circle, in/out)")


@dataclass
class Recording:
    """A session recorded as the robot records it: every 10 ms, from the encoders."""

    t: np.ndarray          # (N,) s
    q: np.ndarray          # (N, 6) rad: q1..q3 motor encoders, q4..q6 wrist encoders
    O_W: np.ndarray        # (N, 3) m, base frame, from the encoders
    O_T: np.ndarray        # (N, 3) m
    O_W_hand: np.ndarray   # (N, 3) the hand's target for W (ground truth of the protocol)
    O_T_true: np.ndarray   # (N, 3) the simulator's exact tip (no quantization)
    faults: int            # ticks in FAULT (must be 0)
    description: str = ""
    meta: dict = field(default_factory=dict)


def hand_guided(environment, path: PlannedPath, backend_config, settle_s: float, grip=None):
    """The clinician's hand moving the probe along `path` around `environment`.

    The path is in the insertion frame of the robot's start pose (backend_config's
    initial joints), held settle_s before and after. Returns the environment and
    the ticks (1 kHz) the whole of it lasts.
    """
    kinematics = core.Kinematics(backend_config.plant_model)
    q0 = backend_config.initial_joints_rad
    frame = core.InsertionFrame.from_probe_axis(kinematics.probe_axis(q0), origin=kinematics.wrist_position(q0))
    O_path = np.asarray(frame.point_to_base(path.I_points))
    hand = core.HandGuidedEnvironment(environment, O_path, settle_s, path.period_s, grip or core.HandGrip())
    return hand, int(round((settle_s + path.duration_s + settle_s) / core.ControllerConfig().period_s))


def record(environment, path: PlannedPath, seed: int = 0, settle_s: float = 0.5,
           encoder_noise_counts: float = 0.0, grip=None, quantize_encoders: bool = True) -> Recording:
    """Run the protocol in FREE mode around `environment` and record it every 10 ms.

    The path is applied from the robot's nominal pose, in the insertion frame
    at the start; the C++ session runs in one batch call. quantize_encoders=False:
    exact encoders (an ablation).
    """
    backend_config = core.SimBackendConfig()
    backend_config.noise_seed = int(seed) + 1
    backend_config.encoder_noise_std_counts = float(encoder_noise_counts)
    backend_config.quantize_encoders = bool(quantize_encoders)
    hand, n_ticks = hand_guided(environment, path, backend_config, settle_s, grip)
    session = core.SimSession(backend_config, environment=hand)
    if session.enable() != core.CommandStatus.ACCEPTED:
        raise RuntimeError("the supervisor refused to enable")
    if session.supervisor.request_mode(core.Mode.FREE) != core.CommandStatus.ACCEPTED:
        raise RuntimeError("the supervisor refused FREE mode")
    period = session.period
    trajectory = session.run(n_ticks)
    every = int(round(RECORD_PERIOD_S / period))
    pick = slice(every - 1, None, every)
    q = np.hstack([trajectory.q_active, trajectory.q_passive])[pick]
    hand_targets = np.array([hand.hand_target(t) for t in trajectory.t[pick]])
    return Recording(
        t=np.array(trajectory.t[pick]),
        q=q,
        O_W=np.array(trajectory.O_W[pick]),
        O_T=np.array(trajectory.O_T[pick]),
        O_W_hand=hand_targets,
        O_T_true=np.array(trajectory.O_T_true[pick]),
        faults=int(np.count_nonzero(trajectory.mode == int(core.Mode.FAULT))),
        description=path.description,
        meta={"seed": seed, "ticks": n_ticks, "settle_s": settle_s},
    )
