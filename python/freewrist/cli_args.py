"""Argument types shared by every ``freewrist`` subcommand.

Each is an argparse ``type=``: a value outside its range is refused at the
command line, with argparse's one line naming the option
(``freewrist targeting: error: argument --rounds: must be an integer in
[1, 1000], got '0'``, exit 2), before anything runs or is written.
"""

from __future__ import annotations

import argparse
import math

# Seeds go to NumPy and to C++ (uint64); one range for every command.
SEED_MAX = 2**32 - 1


def _parse_int(text: str) -> int:
    try:
        return int(str(text).strip(), 10)
    except ValueError:
        raise argparse.ArgumentTypeError(f"expected an integer, got '{text}'") from None


def _parse_float(text: str) -> float:
    try:
        value = float(text)
    except ValueError:
        raise argparse.ArgumentTypeError(f"expected a number, got '{text}'") from None
    if not math.isfinite(value):
        raise argparse.ArgumentTypeError(f"must be a finite number, got '{text}'")
    return value


def int_in(lo: int, hi: int):
    """An integer in [lo, hi]."""
    def parse(text: str) -> int:
        value = _parse_int(text)
        if not lo <= value <= hi:
            raise argparse.ArgumentTypeError(f"must be an integer in [{lo}, {hi}], got '{text}'")
        return value
    parse.__name__ = f"integer in [{lo}, {hi}]"
    return parse


def float_in(lo: float, hi: float, *, lo_open: bool = False):
    """A finite number in [lo, hi] (or (lo, hi] with lo_open)."""
    def parse(text: str) -> float:
        value = _parse_float(text)
        if not ((lo < value) if lo_open else (lo <= value)) or value > hi:
            bracket = "(" if lo_open else "["
            raise argparse.ArgumentTypeError(f"must be a number in {bracket}{lo:g}, {hi:g}], got '{text}'")
        return value
    parse.__name__ = f"number in [{lo:g}, {hi:g}]"
    return parse


def finite_float(text: str) -> float:
    """Any finite number."""
    return _parse_float(text)


seed = int_in(0, SEED_MAX)
seed.__name__ = "seed"
