"""freewrist's log formats beyond CSV: MCAP (Foxglove) and ROS 2 bags (docs/logs.md).

* :func:`write_mcap` writes a simulated session (a ``Trajectory``) as the same
  MCAP log that ``freewrist-rt --mcap`` writes (topics and schemas from
  ``freewrist.mcap_schemas()``, the one definition in C++): joint states, W,
  T, J and its condition, mode, faults, estimator status, timing, the frames
  of the robot (``/tf``) and the scene (probe, set-points, rotation centre,
  tissue rings) for Foxglove's 3-D panel. PyPI ``mcap`` writes it.
* :func:`read_mcap` reads such a log back into columns (the names of the CSV
  log: ``t``, ``W_x`` .. ``T_z``, ``q1`` .. ``q6``, ``mode``, ...).
* :func:`write_ros2_bag` / :func:`read_ros2_bag` write and read a ROS 2 bag
  (``sensor_msgs/msg/JointState`` on ``/joint_states``) with PyPI ``rosbags``:
  no ROS installation needed.

The optional packages are imported when used; a missing one is one clear
``ImportError`` naming the pip package.
"""

from __future__ import annotations

import json
import types
from pathlib import Path

import numpy as np

from . import _core as core

JOINT_NAMES = [f"joint{i}" for i in range(1, 7)]  # as ApolloModel.to_urdf names them
MODE_NAMES = {int(m): m.name for m in core.Mode.__members__.values()}
LEVEL_INFO, LEVEL_WARNING, LEVEL_ERROR = 2, 3, 4


def _require(module: str, package: str):
    import importlib

    try:
        return importlib.import_module(module)
    except ImportError:
        raise ImportError(f"this needs the Python package '{package}': pip install {package}") from None


def _time(ns: int) -> dict:
    return {"sec": int(ns // 1_000_000_000), "nsec": int(ns % 1_000_000_000)}


def _vec(v) -> dict:
    return {"x": float(v[0]), "y": float(v[1]), "z": float(v[2])}


def _num(x):
    x = float(x)
    return x if np.isfinite(x) else None


def _quaternion(R) -> dict:
    """Unit quaternion (x, y, z, w) of a rotation matrix (Shepperd's method)."""
    R = np.asarray(R, dtype=float)
    trace = np.trace(R)
    if trace > 0.0:
        s = 2.0 * np.sqrt(trace + 1.0)
        q = [(R[2, 1] - R[1, 2]) / s, (R[0, 2] - R[2, 0]) / s, (R[1, 0] - R[0, 1]) / s, 0.25 * s]
    else:
        i = int(np.argmax(np.diag(R)))
        j, k = (i + 1) % 3, (i + 2) % 3
        s = 2.0 * np.sqrt(1.0 + R[i, i] - R[j, j] - R[k, k])
        q = [0.0, 0.0, 0.0, (R[k, j] - R[j, k]) / s]
        q[i] = 0.25 * s
        q[j] = (R[j, i] + R[i, j]) / s
        q[k] = (R[k, i] + R[i, k]) / s
    return {"x": q[0], "y": q[1], "z": q[2], "w": q[3]}


def _pose(p) -> dict:
    return {"position": _vec(p), "orientation": {"x": 0.0, "y": 0.0, "z": 0.0, "w": 1.0}}


def _entity(t_ns, id_, spheres=(), lines=(), texts=()) -> dict:
    return {"timestamp": _time(t_ns), "frame_id": "base_link", "id": id_, "lifetime": _time(0),
            "frame_locked": False, "metadata": [], "arrows": [], "cubes": [], "spheres": list(spheres),
            "cylinders": [], "lines": list(lines), "triangles": [], "texts": list(texts), "models": []}


def _sphere(p, diameter, rgb) -> dict:
    return {"pose": _pose(p), "size": _vec([diameter] * 3), "color": {"r": rgb[0], "g": rgb[1], "b": rgb[2], "a": 1.0}}


def _line(points, thickness, rgb, loop=False) -> dict:
    return {"type": 1 if loop else 0, "pose": _pose([0, 0, 0]), "thickness": thickness, "scale_invariant": False,
            "points": [_vec(p) for p in points], "color": {"r": rgb[0], "g": rgb[1], "b": rgb[2], "a": 1.0},
            "colors": [], "indices": []}


def ring_points(ring, n=48) -> np.ndarray:
    """The circle of a SceneRing (n points, base frame), as the C++ writer draws it."""
    normal = np.asarray(ring.O_normal, float)
    normal = normal / np.linalg.norm(normal)
    a = np.cross(normal, [1.0, 0.0, 0.0] if abs(normal[0]) < 0.9 else [0.0, 1.0, 0.0])
    a /= np.linalg.norm(a)
    b = np.cross(normal, a)
    phi = 2.0 * np.pi * np.arange(n) / n
    return np.asarray(ring.O_centre_m) + ring.radius_m * (np.cos(phi)[:, None] * a + np.sin(phi)[:, None] * b)


def scene_rings(scenario) -> list:
    """The rings of a loaded scenario (freewrist.scenarios.load) as SceneRing."""
    rings = []
    for name, element in scenario.elements.items():
        if isinstance(element, core.RingElement):
            rings.append(core.SceneRing(name, element.rest_point, scenario.nominal_axis))
    return rings


def _transforms(kinematics, q, t_ns) -> dict:
    """Each link in its parent, the URDF's tree: joints 1-6, then the probe (fixed to link6) and its tip."""
    transforms, parent_pose = [], np.eye(4)

    def add(parent, child, relative):
        transforms.append({"timestamp": _time(t_ns), "parent_frame_id": parent, "child_frame_id": child,
                           "translation": _vec(relative[:3, 3]), "rotation": _quaternion(relative[:3, :3])})

    for i in range(1, 7):
        pose = np.asarray(kinematics.frame(q, i))
        add("base_link" if i == 1 else f"link{i - 1}", f"link{i}", np.linalg.solve(parent_pose, pose))
        parent_pose = pose
    add("link6", "probe", np.eye(4))
    add("probe", "probe_tip", np.linalg.solve(parent_pose, np.asarray(kinematics.frame(q, 7))))
    return {"transforms": transforms}


def write_mcap(path, trajectory, model=None, rings=(), decimation: int = 10, comment: str = "",
               start_epoch_ns: int = 0, estimator=None) -> int:
    """Write a session's Trajectory (every `decimation`-th tick: 10 = 100 Hz at
    1 kHz) as freewrist's MCAP log; returns the number of records written.
    rings: SceneRing (see scene_rings) drawn once; estimator: its final status
    is written with every record when given (a Trajectory holds no per-tick
    estimator status)."""
    writer_module = _require("mcap.writer", "mcap")
    from . import tissue

    if decimation < 1:
        raise ValueError(f"write_mcap: decimation must be >= 1 (got {decimation})")
    model = model or core.ApolloModel()
    kinematics = core.Kinematics(model)
    length = model.probe_length
    schemas = core.mcap_schemas()
    n = len(trajectory.t)
    rows = np.arange(decimation - 1, n, decimation)
    with open(path, "wb") as f:
        writer = writer_module.Writer(f)
        writer.start(profile="", library="freewrist (Python mcap)")
        channels = {}
        for topic, (name, text) in schemas.items():
            schema_id = writer.register_schema(name=name, encoding="jsonschema", data=text.encode())
            channels[topic] = writer.register_channel(topic=topic, message_encoding="json", schema_id=schema_id,
                                                      metadata={"comment": comment, "scene": ""})

        def put(topic, t_ns, message):
            writer.add_message(channels[topic], log_time=t_ns, publish_time=t_ns, data=json.dumps(message).encode())

        if rings:
            entities = []
            for ring in rings:
                points = ring_points(ring)
                top = np.asarray(ring.O_centre_m) + (points[12] - np.asarray(ring.O_centre_m))
                entities.append(_entity(start_epoch_ns, f"ring/{ring.name}", lines=[_line(points, 0.0015,
                                        (0.85, 0.45, 0.55), loop=True)],
                                        texts=[{"pose": _pose(top), "billboard": True, "font_size": 12,
                                                "scale_invariant": True, "color": {"r": 1, "g": 1, "b": 1, "a": 1},
                                                "text": ring.name}]))
            put("/freewrist/scene", start_epoch_ns, {"deletions": [], "entities": entities})

        health = estimator.health.as_dict() if estimator is not None else None
        last_mode = None
        for k in rows:
            t_s = float(trajectory.t[k])
            t_ns = start_epoch_ns + int(round(t_s * 1e9))
            q = np.concatenate([trajectory.q_active[k], trajectory.q_passive[k]])
            mode = MODE_NAMES[int(trajectory.mode[k])]
            if mode != last_mode:
                put("/freewrist/events", t_ns, {"timestamp": _time(t_ns), "level": LEVEL_ERROR if mode == "FAULT"
                                                else LEVEL_INFO, "message": f"[{t_s:8.3f} s] mode {mode}",
                                                "name": "freewrist", "file": "", "line": 0})
                last_mode = mode
            qd, tau = trajectory.qd_filtered[k], trajectory.tau_command[k]
            put("/joint_states", t_ns, {"timestamp": _time(t_ns), "name": JOINT_NAMES, "position": [float(v) for v in q],
                                        "velocity": [_num(v) for v in qd] + [None] * 3,
                                        "effort": [float(v) for v in tau] + [0.0] * 3})
            I_J = np.asarray(trajectory.I_J[k]).reshape(3, 3)
            W, T = trajectory.O_W[k], trajectory.O_T[k]
            centre = tissue.instantaneous_centre(I_J, W, T - W, length)
            put("/freewrist/tick", t_ns, {
                "timestamp": _time(t_ns), "t_s": t_s, "t_wake_s": t_s, "latency_us": 0.0, "compute_us": 0.0,
                "mode": mode, "fault": core.FaultCause(int(trajectory.fault[k])).name.lower(),
                "status": core.TickStatus(int(trajectory.status[k])).name.lower(),
                "move": core.MoveOutcome(int(trajectory.move[k])).name.lower(),
                "estimator_fallback": bool(trajectory.estimator_fallback[k]),
                "O_W": _vec(W), "O_T": _vec(T), "O_W_setpoint": _vec(trajectory.O_W_setpoint[k]),
                "O_T_setpoint": _vec(trajectory.O_T_setpoint[k]), "O_force_at_W": _vec(trajectory.O_force_at_W[k]),
                "tau_command": [float(v) for v in tau], "I_J": [float(v) for v in I_J.ravel()],
                "J_condition": _num(np.linalg.cond(I_J)),
                "O_rotation_centre": _vec(centre) if np.all(np.isfinite(centre)) else None,
                "estimator": None if health is None else {
                    "status": health["last_status"], "updates_applied": int(health["updates_applied"]),
                    "skipped": int(health["skipped"]), "rejected": int(health["rejected"]),
                    "innovation_m": _num(health["last_innovation"])},
            })
            put("/tf", t_ns, _transforms(kinematics, q, t_ns))
            scene = [_entity(t_ns, "probe", spheres=[_sphere(W, 0.012, (0.2, 0.7, 0.3)), _sphere(T, 0.008, (0.9, 0.2, 0.2))],
                             lines=[_line([W, T], 0.006, (0.8, 0.8, 0.85))]),
                     _entity(t_ns, "setpoints", spheres=[_sphere(trajectory.O_W_setpoint[k], 0.006, (0.2, 0.9, 0.9)),
                                                         _sphere(trajectory.O_T_setpoint[k], 0.006, (1.0, 0.8, 0.1))])]
            deletions = []
            if np.all(np.isfinite(centre)):
                scene.append(_entity(t_ns, "rotation_centre", spheres=[_sphere(centre, 0.01, (0.3, 0.4, 1.0))]))
            else:
                deletions.append({"timestamp": _time(t_ns), "type": 0, "id": "rotation_centre"})
            put("/freewrist/scene", t_ns, {"deletions": deletions, "entities": scene})
        writer.finish()
    return len(rows)


def read_mcap(path) -> dict:
    """freewrist's MCAP log as columns: t (s), W_x..T_z, Wd_x..Wd_z, Td_x..Td_z,
    q1..q6 (rad), tau1..tau3, J_xx..J_zz (insertion frame), J_condition,
    rotation centre (C_x..C_z, NaN where none), mode, fault, status, move
    (strings), fallback (0/1), latency_us, compute_us; plus "events": the
    /freewrist/events messages as (t_s, level, text). Raises ValueError when
    the file has no /freewrist/tick channel (not a freewrist log: replay
    reads other MCAP files through a topic mapping)."""
    reader_module = _require("mcap.reader", "mcap")
    ticks, joints, events = [], {}, []
    with open(path, "rb") as f:
        reader = reader_module.make_reader(f)
        for _schema, channel, message in reader.iter_messages(topics=["/freewrist/tick", "/joint_states",
                                                                      "/freewrist/events"]):
            data = json.loads(message.data)
            if channel.topic == "/freewrist/tick":
                ticks.append(data)
            elif channel.topic == "/joint_states":
                joints[message.log_time] = data
            else:
                events.append((message.log_time, data.get("level", 0), data.get("message", "")))
    if not ticks:
        raise ValueError(f"{path}: no /freewrist/tick messages: not a freewrist MCAP log")
    out = {"t": np.array([m["t_s"] for m in ticks], dtype=float)}

    def vec(key):
        return np.array([[m[key]["x"], m[key]["y"], m[key]["z"]] for m in ticks], dtype=float)

    for key, prefix in [("O_W", "W"), ("O_T", "T"), ("O_W_setpoint", "Wd"), ("O_T_setpoint", "Td")]:
        values = vec(key)
        for i, axis in enumerate("xyz"):
            out[f"{prefix}_{axis}"] = values[:, i]
    centres = np.array([[np.nan] * 3 if m.get("O_rotation_centre") is None else
                        [m["O_rotation_centre"][a] for a in "xyz"] for m in ticks], dtype=float)
    for i, axis in enumerate("xyz"):
        out[f"C_{axis}"] = centres[:, i]
    J = np.array([m["I_J"] for m in ticks], dtype=float)
    for r, row in enumerate("xyz"):
        for c, col in enumerate("xyz"):
            out[f"J_{row}{col}"] = J[:, 3 * r + c]
    out["J_condition"] = np.array([np.nan if m["J_condition"] is None else m["J_condition"] for m in ticks])
    tau = np.array([m["tau_command"] for m in ticks], dtype=float)
    for i in range(3):
        out[f"tau{i + 1}"] = tau[:, i]
    for key in ("mode", "fault", "status", "move"):
        out[key] = np.array([m[key] for m in ticks])
    out["fallback"] = np.array([int(m["estimator_fallback"]) for m in ticks])
    out["latency_us"] = np.array([m["latency_us"] for m in ticks], dtype=float)
    out["compute_us"] = np.array([m["compute_us"] for m in ticks], dtype=float)
    out["estimator_status"] = np.array(["" if m.get("estimator") is None else m["estimator"]["status"] for m in ticks])
    # Joint states: matched to the ticks by log time (written together).
    tick_times = [_time_ns(m["timestamp"]) for m in ticks]
    if all(t in joints for t in tick_times):
        q = np.array([joints[t]["position"] for t in tick_times], dtype=float)
        for i in range(6):
            out[f"q{i + 1}"] = q[:, i]
    t0 = tick_times[0] - int(round(out["t"][0] * 1e9))
    out["events"] = [((t - t0) * 1e-9, level, text) for t, level, text in events]
    return out


def _time_ns(stamp) -> int:
    return int(stamp["sec"]) * 1_000_000_000 + int(stamp["nsec"])


# ---------------------------------------------------------------- a study's sessions

SESSION_FIELDS = ("t", "mode", "fault", "status", "move", "estimator_fallback", "q_active", "qd_filtered",
                  "q_passive", "O_W", "O_T", "O_W_setpoint", "O_T_setpoint", "O_force_at_W", "tau_command", "I_J")


class SessionLog:
    """The ticks of a study's session kept for its MCAP log and its 3-D figure:
    the Trajectory fields that write_mcap and write_csv read, every `every`-th
    tick (copies; 10 = 100 Hz at 1 kHz), appended run by run (a study appends
    each move), and the scenario's rings (SceneRing, see scene_rings).
    `trajectory()` gives the whole log as one Trajectory-like object
    (write_mcap(path, log.trajectory(), rings=log.rings, decimation=1))."""

    def __init__(self, every: int = 10, rings=()):
        if isinstance(every, bool) or not isinstance(every, int) or every < 1:
            raise ValueError(f"SessionLog.every: must be an integer >= 1 (got {every!r})")
        self.every = every
        self.rings = list(rings)
        self._parts = {name: [] for name in SESSION_FIELDS}

    def append(self, trajectory) -> None:
        """Keep every `every`-th tick of one run (a Trajectory or TickRecords)."""
        rows = slice(self.every - 1, None, self.every)
        columns = {name: np.array(np.asarray(getattr(trajectory, name))[rows]) for name in SESSION_FIELDS}
        if len(columns["t"]) and self._parts["t"] and not columns["t"][0] > self._parts["t"][-1][-1]:
            raise ValueError("SessionLog.append: the run starts before the end of the last one (time must increase)")
        for name, values in columns.items():
            self._parts[name].append(values)

    def __len__(self) -> int:
        return sum(len(part) for part in self._parts["t"])

    def runs(self, name: str) -> list:
        """One field, a list with one array per appended run."""
        return list(self._parts[name])

    def trajectory(self) -> types.SimpleNamespace:
        """Every appended run in one, as write_mcap and write_csv read a Trajectory."""
        return types.SimpleNamespace(**{name: np.concatenate(parts) if parts else np.zeros(0)
                                        for name, parts in self._parts.items()})


# ---------------------------------------------------------------- CSV export

CSV_HEADER = ("t,t_wake,latency_us,compute_us,mode,fault,status,move,fallback,"
              "W_x,W_y,W_z,T_x,T_y,T_z,Wd_x,Wd_y,Wd_z,q1,q2,q3,q4,q5,q6,tau1,tau2,tau3,"
              "J_xx,J_xy,J_xz,J_yx,J_yy,J_yz,J_zx,J_zy,J_zz")


def write_csv(path, trajectory, decimation: int = 10, comment: str = "", time_column: str = "t",
              time_scale: float = 1.0, angle_scale: float = 1.0, positions: bool = True) -> int:
    """A session's Trajectory as freewrist-rt's CSV log (the same columns,
    rt/rt_log.hpp; every `decimation`-th tick), which `freewrist replay` reads.
    time_column / time_scale / angle_scale write other units (e.g. "t_ns", 1e9,
    180/pi: what a ROS tool exports) to test readers; the defaults are s and rad.
    positions=False leaves out W, T and W's set-point (a joints-only log).
    Returns the number of rows."""
    if decimation < 1:
        raise ValueError(f"write_csv: decimation must be >= 1 (got {decimation})")
    rows = np.arange(decimation - 1, len(trajectory.t), decimation)
    header = CSV_HEADER.replace("t,t_wake", f"{time_column},t_wake", 1)
    if not positions:
        header = header.replace("W_x,W_y,W_z,T_x,T_y,T_z,Wd_x,Wd_y,Wd_z,", "")
    with open(path, "w", encoding="utf-8") as f:
        for line in comment.splitlines():
            f.write(f"# {line}\n")
        f.write(header + "\n")
        for k in rows:
            t = float(trajectory.t[k])
            q = np.concatenate([trajectory.q_active[k], trajectory.q_passive[k]]) * angle_scale
            cells = [repr(t * time_scale) if time_scale == 1.0 else f"{round(t * time_scale):d}", repr(t), "0", "0",
                     MODE_NAMES[int(trajectory.mode[k])], core.FaultCause(int(trajectory.fault[k])).name.lower(),
                     core.TickStatus(int(trajectory.status[k])).name.lower(),
                     core.MoveOutcome(int(trajectory.move[k])).name.lower(), str(int(trajectory.estimator_fallback[k]))]
            groups = [trajectory.O_W[k], trajectory.O_T[k], trajectory.O_W_setpoint[k]] if positions else []
            for v in groups + [q, trajectory.tau_command[k], np.asarray(trajectory.I_J[k]).ravel()]:
                cells += [repr(float(x)) for x in v]
            f.write(",".join(cells) + "\n")
    return len(rows)


# ---------------------------------------------------------------- ROS 2 bags


def write_ros2_bag(path, t_s, q, qd=None, tau=None, names=JOINT_NAMES, topic="/joint_states",
                   start_epoch_ns: int = 1_700_000_000_000_000_000, storage: str = "sqlite3") -> None:
    """A ROS 2 bag (a folder: metadata.yaml and the storage file) with one
    sensor_msgs/msg/JointState per sample on `topic` (header stamps and log
    times start_epoch_ns + t). storage: "sqlite3" (.db3) or "mcap"."""
    rosbag2 = _require("rosbags.rosbag2", "rosbags")
    typesys = _require("rosbags.typesys", "rosbags")
    store = typesys.get_typestore(typesys.Stores.ROS2_HUMBLE)
    JointState = store.types["sensor_msgs/msg/JointState"]
    Header = store.types["std_msgs/msg/Header"]
    Time = store.types["builtin_interfaces/msg/Time"]
    q = np.asarray(q, dtype=float)
    n, m = q.shape
    qd = np.zeros((n, 0)) if qd is None else np.asarray(qd, dtype=float)
    tau = np.zeros((n, 0)) if tau is None else np.asarray(tau, dtype=float)
    storage_id = {"sqlite3": rosbag2.StoragePlugin.SQLITE3, "mcap": rosbag2.StoragePlugin.MCAP}[storage]
    with rosbag2.Writer(Path(path), version=8, storage_plugin=storage_id) as writer:
        connection = writer.add_connection(topic, JointState.__msgtype__, typestore=store)
        for k in range(n):
            stamp_ns = start_epoch_ns + int(round(float(t_s[k]) * 1e9))
            message = JointState(header=Header(stamp=Time(sec=stamp_ns // 1_000_000_000, nanosec=stamp_ns % 1_000_000_000),
                                               frame_id="base_link"),
                                 name=list(names[:m]), position=q[k], velocity=qd[k], effort=tau[k])
            writer.write(connection, stamp_ns, store.serialize_cdr(message, JointState.__msgtype__))


def read_ros2_bag(path, topic: str | None = None) -> dict:
    """The sensor_msgs/msg/JointState messages of a ROS 2 bag (a folder, or its
    .db3 / .mcap file) as {"t_ns": header stamps (int, ns), "log_time_ns",
    joint name: positions (rad)}. topic: default the only JointState topic."""
    highlevel = _require("rosbags.highlevel", "rosbags")
    typesys = _require("rosbags.typesys", "rosbags")
    path = Path(path)
    bag = path.parent if path.is_file() and (path.parent / "metadata.yaml").exists() else path
    store = typesys.get_typestore(typesys.Stores.ROS2_HUMBLE)
    with highlevel.AnyReader([bag], default_typestore=store) as reader:
        states = [c for c in reader.connections if c.msgtype == "sensor_msgs/msg/JointState"]
        if topic is not None:
            states = [c for c in states if c.topic == topic]
        if not states:
            available = sorted({f"{c.topic} ({c.msgtype})" for c in reader.connections})
            raise ValueError(f"{path}: no sensor_msgs/msg/JointState topic{'' if topic is None else ' ' + topic}"
                             f" (topics: {', '.join(available) or 'none'})")
        if len({c.topic for c in states}) > 1:
            raise ValueError(f"{path}: several JointState topics ({', '.join(sorted({c.topic for c in states}))}):"
                             " give --topic")
        stamps, log_times, columns = [], [], {}
        for connection, log_time, raw in reader.messages(connections=states):
            message = reader.deserialize(raw, connection.msgtype)
            stamps.append(int(message.header.stamp.sec) * 1_000_000_000 + int(message.header.stamp.nanosec))
            log_times.append(int(log_time))
            for name, value in zip(message.name, message.position):
                columns.setdefault(name, []).append(float(value))
    lengths = {name: len(v) for name, v in columns.items()}
    if any(n != len(stamps) for n in lengths.values()):
        raise ValueError(f"{path}: the JointState messages do not all name the same joints ({lengths} of "
                         f"{len(stamps)} messages)")
    out = {"t_ns": np.array(stamps, dtype=np.int64), "log_time_ns": np.array(log_times, dtype=np.int64)}
    out.update({name: np.array(v) for name, v in columns.items()})
    return out
