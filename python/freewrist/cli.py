"""The freewrist command line: ``freewrist <command> [options]``.

Each command lives in its own module, which defines ``register(subparsers)``:
it adds its parser and sets ``func`` (called with the parsed arguments,
returning an exit code).
"""

from __future__ import annotations

import argparse
import importlib
import sys

COMMAND_MODULES = [
    "freewrist.demo",
    "freewrist.stability",
    "freewrist.reliability",
    "freewrist.replay",
    "freewrist.urdf",
    "freewrist.view",
    "freewrist.experiments.reconstruction",
    "freewrist.experiments.targeting",
    "freewrist.experiments.monte_carlo",
    "freewrist.experiments.ablation",
    "freewrist.experiments.report",
    "freewrist.sweep.cli",
]


def build_parser() -> argparse.ArgumentParser:
    parser = argparse.ArgumentParser(
        prog="freewrist",
        description="Free-wrist comanipulator: simulated sessions, estimator studies and reports.",
    )
    from . import __version__

    parser.add_argument("--version", action="version", version=f"freewrist {__version__}")
    subparsers = parser.add_subparsers(dest="command", required=True, metavar="COMMAND")
    for module_name in COMMAND_MODULES:
        importlib.import_module(module_name).register(subparsers)
    return parser


def parse(parser: argparse.ArgumentParser, argv: list[str] | None = None) -> argparse.Namespace:
    """parse_args, and refuse what argparse lets through unconverted: `--opt=--`
    leaves an option's value as [] without calling its type (SystemExit 2)."""
    args = parser.parse_args(argv)
    subparser = parser._subparsers._group_actions[0].choices.get(getattr(args, "command", None))  # noqa: SLF001
    for action in (subparser._actions if subparser else []):  # noqa: SLF001
        value = getattr(args, action.dest, None)
        if action.nargs is None and action.type is not None and isinstance(value, list):
            subparser.error(f"argument {'/'.join(action.option_strings)}: expected one value")
    return args


def main(argv: list[str] | None = None) -> int:
    parser = build_parser()
    args = parse(parser, argv)
    try:
        return int(args.func(args) or 0)
    except (ValueError, OSError, ImportError) as error:  # configuration, file and missing-package errors: one line
        print(f"freewrist {args.command}: error: {error}", file=sys.stderr)
        return 2


if __name__ == "__main__":
    sys.exit(main())
