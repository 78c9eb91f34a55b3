"""``freewrist export-urdf``: the Apollo model as URDF (ApolloModel.to_urdf),
for ROS 2 / ros2_control, Pinocchio, RViz and Foxglove (docs/model.md)."""

from __future__ import annotations

import sys
from pathlib import Path

from . import _core as core


def _command(args) -> int:
    text = core.ApolloModel().to_urdf(robot_name=args.robot_name, hardware_plugin=args.hardware_plugin,
                                      ros2_control=not args.no_ros2_control, visuals=not args.no_visuals)
    if args.out is None:
        sys.stdout.write(text)
        return 0
    path = Path(args.out)
    if path.parent != Path(""):
        path.parent.mkdir(parents=True, exist_ok=True)
    path.write_text(text, encoding="utf-8")
    print(f"freewrist export-urdf: wrote {path} (check it with: check_urdf {path})")
    return 0


def register(subparsers) -> None:
    parser = subparsers.add_parser(
        "export-urdf", help="write the Apollo model as URDF (joints, limits, inertias, the probe, ros2_control)",
        description=__doc__.split("\n\n")[0])
    parser.add_argument("--out", metavar="FILE", help="where to write it (default: standard output)")
    parser.add_argument("--robot-name", default="apollo", help="the <robot name> (default apollo)")
    parser.add_argument("--hardware-plugin", default="mock_components/GenericSystem",
                        help="the ros2_control hardware plugin (default mock_components/GenericSystem)")
    parser.add_argument("--no-ros2-control", action="store_true", help="leave out the <ros2_control> block")
    parser.add_argument("--no-visuals", action="store_true", help="leave out the cylinders drawn for each link")
    parser.set_defaults(func=_command)
