"""``freewrist demo``: a short simulated session, FREE then LOCKED with a push.

The session runs in C++ (SimSession: the simulated Apollo and the supervisor
that drives it) in a few batch calls; this module only scripts the phases and
summarises the trajectories.
"""

from __future__ import annotations

import json
import sys
from dataclasses import asdict, dataclass

import numpy as np

from . import _core as core
from .cli_args import float_in


@dataclass
class DemoSummary:
    free_push_displacement_mm: float   # how far a 2 N hand push moved W in FREE
    free_hold_drift_mm: float          # drift of W over the hands-off part of FREE
    locked_push_n: float
    locked_max_deflection_mm: float    # peak |W - W_locked| under the push
    locked_final_error_mm: float       # static error at the end, the push still on
    locked_settle_time_s: float        # from the push to the error staying below 0.1 mm
    max_abs_torque_nm: list            # per joint, over the whole session
    torque_limit_nm: list
    all_torques_finite: bool
    final_mode: str
    ticks: int
    fault: str = "none"                # the supervisor's latched fault cause, if the session faulted
    fault_time_s: float | None = None  # when it latched (s since enable)


def run_demo(push_n: float = 5.0, free_push_n: float = 2.0) -> tuple[DemoSummary, dict]:
    session = core.SimSession()
    status = session.enable()
    if status != core.CommandStatus.ACCEPTED:
        raise RuntimeError(f"the supervisor refused to enable: {status}")
    period = session.period
    ticks = lambda seconds: int(round(seconds / period))  # noqa: E731

    phases = {}
    phases["locked_settle"] = session.run(ticks(0.5))

    session.supervisor.request_mode(core.Mode.FREE)
    hand = np.zeros((ticks(0.5), 3))
    hand[:, 1] = free_push_n  # a light hand push sideways (+y)
    phases["free_push"] = session.run(ticks(0.5), hand)
    phases["free_hold"] = session.run(ticks(3.0), np.zeros(3))

    session.supervisor.request_mode(core.Mode.LOCKED)
    phases["locked_before_push"] = session.run(ticks(0.5))
    phases["locked_push"] = session.run(ticks(8.0), np.array([0.0, 0.0, -push_n]))

    free_push = phases["free_push"]
    free_hold = phases["free_hold"]
    locked = phases["locked_push"]
    W0 = free_push.O_W[0]
    # FREE hands-off drift: once the push is released, the arm coasts on its
    # momentum until friction stops it; drift is measured over the last 2 s.
    hold_tail = free_hold.O_W[ticks(1.0):]
    error = np.linalg.norm(locked.O_W - locked.O_W_setpoint, axis=1) * 1e3
    above = np.nonzero(error >= 0.1)[0]
    settle = (above[-1] + 1) * period if above.size else 0.0
    torques = np.vstack([p.tau_command for p in phases.values()])
    summary = DemoSummary(
        free_push_displacement_mm=float(np.linalg.norm(free_hold.O_W[0] - W0) * 1e3),
        free_hold_drift_mm=float(np.linalg.norm(hold_tail[-1] - hold_tail[0]) * 1e3),
        locked_push_n=push_n,
        locked_max_deflection_mm=float(error.max()),
        locked_final_error_mm=float(error[-1]),
        locked_settle_time_s=float(settle),
        max_abs_torque_nm=np.abs(torques).max(axis=0).round(4).tolist(),
        torque_limit_nm=core.ApolloModel().joint_torque_max[:3].tolist(),
        all_torques_finite=bool(np.isfinite(torques).all()),
        final_mode=core.Mode(int(locked.mode[-1])).name,
        ticks=int(sum(len(p) for p in phases.values())),
    )
    if session.supervisor.mode == core.Mode.FAULT:
        summary.fault = session.supervisor.fault_cause.name
        times = np.concatenate([p.t for p in phases.values()])
        modes = np.concatenate([p.mode for p in phases.values()])
        faulted = np.nonzero(modes == int(core.Mode.FAULT))[0]
        summary.fault_time_s = float(times[faulted[0]]) if faulted.size else None
    return summary, phases


def format_summary(s: DemoSummary) -> str:
    if s.fault != "none":
        when = f" at {s.fault_time_s:.3f} s" if s.fault_time_s is not None else ""
        return "\n".join([
            "freewrist demo: simulated Apollo, free space, 1 kHz torque loop",
            f"  FAULT {s.fault}{when}: the supervisor latched a fault (brakes on); the session's figures"
            f" are not a controller's response to a {s.locked_push_n:g} N push",
            f"  torques: max |tau| per joint {s.max_abs_torque_nm} N m (limits {s.torque_limit_nm}),"
            f" all finite: {s.all_torques_finite}",
            f"  {s.ticks} ticks, final mode {s.final_mode}",
        ])
    lines = [
        "freewrist demo: simulated Apollo, free space, 1 kHz torque loop",
        f"  FREE   : a {2.0:.0f} N hand push moved W by {s.free_push_displacement_mm:8.2f} mm;"
        f" hands off, W drifted {s.free_hold_drift_mm:.4f} mm over 2 s",
        f"  LOCKED : a {s.locked_push_n:g} N push deflected W by at most {s.locked_max_deflection_mm:.2f} mm"
        f" (soft), error {s.locked_final_error_mm:.4f} mm at the end with the push still on",
        f"           below 0.1 mm for good after {s.locked_settle_time_s:.2f} s (integral action)",
        f"  torques: max |tau| per joint {s.max_abs_torque_nm} N m (limits {s.torque_limit_nm}),"
        f" all finite: {s.all_torques_finite}",
        f"  {s.ticks} ticks, final mode {s.final_mode}",
    ]
    return "\n".join(lines)


def _command(args) -> int:
    summary, _ = run_demo(push_n=args.push)
    print(format_summary(summary))
    if args.json:
        with open(args.json, "w", encoding="utf-8") as f:
            json.dump(asdict(summary), f, indent=2, allow_nan=False)
        print(f"  summary written to {args.json}")
    if summary.fault != "none":
        print(f"freewrist demo: the session ended in FAULT ({summary.fault})", file=sys.stderr)
        return 3
    return 0


def register(subparsers) -> None:
    parser = subparsers.add_parser("demo", help="a short simulated session: FREE, then LOCKED with a push")
    parser.add_argument("--push", type=float_in(-1000.0, 1000.0), default=5.0,
                        help="push at W in LOCKED, N, in [-1000, 1000] (default 5; exit 3 if the session faults)")
    parser.add_argument("--json", metavar="FILE", help="also write the summary as JSON")
    parser.set_defaults(func=_command)
