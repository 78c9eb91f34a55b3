"""``freewrist view LOG``: a Rerun recording (.rrd) of a session, no viewer needed.

The log is anything ``freewrist replay`` reads (CSV, freewrist MCAP, a ROS 2
bag; the same --map / --time-unit / --angle-unit options). The recording
(PyPI ``rerun-sdk``; open it with ``rerun FILE.rrd``) holds, on the timeline
``t`` (seconds since the first sample), in the base frame (z up, metres):

* ``world/robot``: the arm as a line through the frames' origins, base ->
  joints 1-3 -> W, and ``world/probe`` W -> T (when the log has the joints;
  otherwise the probe only);
* ``world/W``, ``world/T``: the points, and ``world/paths/W``, ``world/paths/T``
  their whole paths (static);
* ``world/tissue/<ring>``: the tissue rings, from an MCAP log's scene or from
  ``--scenario NAME``;
* ``world/rotation_centre``: the instantaneous centre of rotation of the
  probe from the J an estimator (``--estimator``, default broyden) builds
  over the log (freewrist.tissue.instantaneous_centre), cleared where none is
  finite;
* ``plots/error_mm``: that estimator's a-posteriori reconstruction error, and
  ``log/mode``: the mode changes the log records.
"""

from __future__ import annotations

import json
import sys
from pathlib import Path

import numpy as np

from . import _core as core
from . import logs, replay, tissue

RING_COLOR = (217, 115, 140)
MODE_COLORS = {"FREE": (66, 146, 198), "LOCKED": (150, 150, 150), "ADJUSTMENT": (253, 141, 60), "FAULT": (222, 45, 38)}


def _rerun():
    try:
        import rerun as rr
    except ImportError:
        raise ImportError("freewrist view needs the Python package 'rerun-sdk': pip install 'freewrist[view]' "
                          "(or pip install rerun-sdk)") from None
    return rr


def mcap_rings(path) -> list:
    """The ring loops of a freewrist MCAP log's scene: [(name, (n, 3) points)]."""
    reader_module = logs._require("mcap.reader", "mcap")
    rings = []
    with open(path, "rb") as f:
        for _schema, _channel, message in reader_module.make_reader(f).iter_messages(topics=["/freewrist/scene"]):
            for entity in json.loads(message.data)["entities"]:
                if entity["id"].startswith("ring/") and entity["lines"]:
                    points = np.array([[p["x"], p["y"], p["z"]] for p in entity["lines"][0]["points"]])
                    rings.append((entity["id"][len("ring/"):], points))
            if rings:
                break
    return rings


def robot_points(kinematics, q) -> np.ndarray:
    """Base, the origins of frames 1-3 (the arm) and W: the arm's polyline."""
    points = [np.zeros(3)]
    for i in (1, 2, 3, 4):
        points.append(np.asarray(kinematics.frame(q, i))[:3, 3])
    return np.array(points)


def write_recording(log: replay.ReplayLog, path, estimator: str = "broyden", rings=(), every: int = 1,
                    model=None) -> dict:
    """Write the recording of `log` to `path` (.rrd); returns what it holds
    (samples, entities, rings, finite rotation centres)."""
    rr = _rerun()
    model = model or core.ApolloModel()
    kinematics = core.Kinematics(model)
    result = replay.run_replay(log, [estimator])
    rec = result.results[estimator]
    J = np.asarray(rec.J_history).reshape(len(log), 3, 3)
    centres = tissue.instantaneous_centre(J, log.O_W, log.O_T - log.O_W, model.probe_length)
    t = log.t - log.t[0]
    error_mm = np.linalg.norm(rec.error, axis=1) * 1e3

    stream = rr.RecordingStream("freewrist_view")
    stream.save(str(path))
    stream.log("world", rr.ViewCoordinates.RIGHT_HAND_Z_UP, static=True)
    stream.log("world/paths/W", rr.LineStrips3D([log.O_W], colors=[(60, 180, 90)], radii=0.0005), static=True)
    stream.log("world/paths/T", rr.LineStrips3D([log.O_T], colors=[(220, 60, 60)], radii=0.0005), static=True)
    for name, points in rings:
        loop = np.vstack([points, points[:1]])
        stream.log(f"world/tissue/{name}", rr.LineStrips3D([loop], colors=[RING_COLOR], radii=0.001,
                                                            labels=[name]), static=True)
    last_mode = None
    finite_centres = 0
    for k in range(0, len(log), max(1, every)):
        stream.set_time("t", duration=float(t[k]))
        if log.q is not None:
            stream.log("world/robot", rr.LineStrips3D([robot_points(kinematics, log.q[k])], colors=[(200, 200, 210)],
                                                      radii=0.006))
        stream.log("world/probe", rr.LineStrips3D([[log.O_W[k], log.O_T[k]]], colors=[(230, 230, 235)], radii=0.004))
        stream.log("world/W", rr.Points3D([log.O_W[k]], colors=[(60, 180, 90)], radii=0.006))
        stream.log("world/T", rr.Points3D([log.O_T[k]], colors=[(220, 60, 60)], radii=0.004))
        if np.all(np.isfinite(centres[k])):
            stream.log("world/rotation_centre", rr.Points3D([centres[k]], colors=[(80, 100, 255)], radii=0.005,
                                                            labels=["rotation centre"]))
            finite_centres += 1
        else:
            stream.log("world/rotation_centre", rr.Clear(recursive=False))
        stream.log("plots/error_mm", rr.Scalars(float(error_mm[k])))
        if log.modes is not None and log.modes[k] != last_mode:
            last_mode = str(log.modes[k])
            stream.log("log/mode", rr.TextLog(f"mode {last_mode}", level="INFO",
                                              color=MODE_COLORS.get(last_mode, (255, 255, 255))))
    stream.flush()
    stream.disconnect()
    entities = ["world/paths/W", "world/paths/T", "world/probe", "world/W", "world/T", "world/rotation_centre",
                "plots/error_mm"] + [f"world/tissue/{name}" for name, _ in rings]
    if log.q is not None:
        entities.append("world/robot")
    if log.modes is not None:
        entities.append("log/mode")
    return {"samples": len(range(0, len(log), max(1, every))), "entities": sorted(entities), "rings": len(rings),
            "finite_rotation_centres": finite_centres, "estimator": estimator}


def _command(args) -> int:
    log = replay.read_log(args.log, mapping=replay.parse_mapping(args.map), time_unit=args.time_unit,
                          angle_unit=args.angle_unit, topic=args.topic)
    for warning in log.warnings:
        print(f"freewrist view: warning: {warning}", file=sys.stderr)
    rings = []
    if args.scenario:
        from . import scenarios

        rings = [(r.name, logs.ring_points(r)) for r in logs.scene_rings(scenarios.load(args.scenario))]
    elif Path(args.log).suffix == ".mcap":
        rings = mcap_rings(args.log)
    out = Path(args.out) if args.out else Path("out") / "view" / (Path(args.log).stem + ".rrd")
    out.parent.mkdir(parents=True, exist_ok=True)
    summary = write_recording(log, out, estimator=args.estimator, rings=rings, every=args.every)
    print(f"freewrist view: wrote {out}: {summary['samples']} samples of {len(summary['entities'])} entities "
          f"({summary['rings']} rings, rotation centre from {args.estimator} at {summary['finite_rotation_centres']} "
          f"samples); open it with: rerun {out}")
    return 0


def register(subparsers) -> None:
    parser = subparsers.add_parser("view", help="write a Rerun recording (.rrd) of a log: robot, probe, rings, paths, "
                                                "the estimated rotation centre", description=__doc__.split("\n\n")[0])
    parser.add_argument("log", metavar="LOG", help="what freewrist replay reads (CSV, MCAP, ROS 2 bag)")
    parser.add_argument("--out", metavar="FILE.rrd", help="the recording (default out/view/<log name>.rrd)")
    parser.add_argument("--estimator", default="broyden", choices=replay.ESTIMATOR_NAMES,
                        help="the estimator of J whose rotation centre is drawn (default broyden)")
    parser.add_argument("--scenario", help="draw this scenario's tissue rings (an MCAP log's own are drawn otherwise)")
    parser.add_argument("--every", type=int, default=1, help="log every N-th sample (default 1)")
    parser.add_argument("--map", action="append", metavar="NAME=COLUMN", help="as freewrist replay --map")
    parser.add_argument("--time-unit", choices=list(replay.TIME_UNITS), help="as freewrist replay --time-unit")
    parser.add_argument("--angle-unit", choices=list(replay.ANGLE_UNITS), default="rad",
                        help="as freewrist replay --angle-unit")
    parser.add_argument("--topic", help="the JointState topic of a ROS 2 bag")
    parser.set_defaults(func=_command)
