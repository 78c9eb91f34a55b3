"""Study conditions: which effects of the simulator are on, and the few controller and estimator
settings an ablation changes. Every "why our figures differ" sentence of the report rests on a run
under conditions that turn the named effect off (``freewrist ablation``, or the flags below on any
study command).

>>> from freewrist.experiments.conditions import Conditions
>>> off = Conditions(breathing=False)            # the same study, breathing switched off
>>> raw = off.apply_to_scenario(scenarios.read_raw("vagina"))
>>> off.label(), off.cli_flags()
('breathing off', ['--no-breathing'])

Flags (every study command takes them): ``--no-breathing``, ``--no-creep``, ``--no-quantisation``
(exact encoders), ``--linear-tissue`` (no stiffening with deflection), ``--no-friction`` (shaft
friction), ``--no-explore`` (no FREE sweep before the moves), ``--no-identification`` (no
identification motion before a refusal), ``--linear-open-loop`` (the paper's Eq. 4 instead of the
rigid-probe open loop), ``--no-feedforward`` (the closed loop without the tissue motion's
feed-forward), ``--no-move-hysteresis`` (a closed-loop move under way stops at the refusal threshold itself),
``--min-singular-value X`` (the refusal
threshold of J), ``--estimator-param NAME=VALUE`` (repeatable, e.g. ``alpha=0.05``: on top of the
paper's parameters).
"""

from __future__ import annotations

import copy
import math
from dataclasses import dataclass, field

from .. import _core as core
from ..cli_args import float_in

__all__ = ["Conditions", "BASELINE", "add_arguments", "from_arguments"]


@dataclass(frozen=True)
class Conditions:
    """What a study runs under. The defaults are the simulator as shipped (every effect on)."""

    breathing: bool = True          # the scenario's [breathing] table (physiological motion)
    creep: bool = True              # every element's creep table
    quantize_encoders: bool = True  # the simulated encoders' quantisation (17-bit wrist, motor counts)
    stiffening: bool = True         # every element's stiffening_length_m (the foam's nonlinearity)
    friction: bool = True           # the shaft's friction
    explore: bool = True            # the clinician's FREE sweep before the moves
    identification: bool = True     # the identification motion before a move J would refuse
    rigid_open_loop: bool = True    # the open loop's rigid-probe model (off: the paper's Eq. 4)
    feedforward: bool = True        # the closed loop's feed-forward of the tissue's motion
    move_hysteresis: bool = True    # a closed-loop move goes on down to closed_loop_singular_value_ratio x the threshold
    min_singular_value: float | None = None  # None: ControllerConfig's default
    estimator_params: tuple = field(default_factory=tuple)  # ((name, value), ...) on top of the paper's

    def __post_init__(self):
        if self.min_singular_value is not None and not (math.isfinite(self.min_singular_value)
                                                        and self.min_singular_value > 0):
            raise ValueError(f"min_singular_value: must be a finite number > 0 (got {self.min_singular_value!r})")
        params = tuple(sorted(dict(self.estimator_params).items()))
        for name, value in params:
            if not isinstance(name, str) or not isinstance(value, (int, float)) or not math.isfinite(value):
                raise ValueError(f"estimator_params: {name!r}: must be a finite number (got {value!r})")
        object.__setattr__(self, "estimator_params", params)

    # ------------------------------------------------------------ applying them

    def apply_to_scenario(self, raw: dict) -> dict:
        """A copy of raw scenario data with the effects that are off removed."""
        raw = copy.deepcopy(raw)
        elements = [e for key in ("ring", "point_contact") for e in raw.get(key, []) or []]
        if not self.breathing and raw.get("breathing") is not None:
            raw["breathing"]["amplitude_m"] = [0.0, 0.0, 0.0]
        if not self.creep:
            for element in elements:
                element.pop("creep", None)
        if not self.stiffening:
            for element in elements:
                element.pop("stiffening_length_m", None)
        if not self.friction and raw.get("friction") is not None:
            raw["friction"]["coulomb_n"] = 0.0
            raw["friction"]["normal_coefficient"] = 0.0
        return raw

    def backend_config(self) -> core.SimBackendConfig:
        config = core.SimBackendConfig()
        config.quantize_encoders = self.quantize_encoders
        return config

    def controller_config(self, base: core.ControllerConfig | None = None) -> core.ControllerConfig:
        config = base if base is not None else core.ControllerConfig()
        targeting = config.targeting
        if self.min_singular_value is not None:
            targeting.min_singular_value = float(self.min_singular_value)
        if not self.identification:
            identification = targeting.identification
            identification.enabled = False
            targeting.identification = identification
        if not self.rigid_open_loop:
            targeting.open_loop_model = core.OpenLoopModel.LINEAR
        if not self.feedforward:
            targeting.tissue_feedforward = False
        if not self.move_hysteresis:
            targeting.closed_loop_singular_value_ratio = 1.0
        config.targeting = targeting
        return config

    @property
    def is_baseline(self) -> bool:
        return self == BASELINE

    # ------------------------------------------------------------ naming them

    def label(self) -> str:
        parts = [name for name, on in (("breathing", self.breathing), ("creep", self.creep),
                                       ("quantisation", self.quantize_encoders), ("friction", self.friction),
                                       ("FREE sweep", self.explore), ("identification motion", self.identification),
                                       ("feed-forward", self.feedforward),
                                       ("move hysteresis", self.move_hysteresis)) if not on]
        words = [f"{p} off" for p in parts]
        if not self.stiffening:
            words.append("linear tissue")
        if not self.rigid_open_loop:
            words.append("linear open loop (Eq. 4)")
        if self.min_singular_value is not None:
            words.append(f"refusal threshold {self.min_singular_value:g}")
        words += [f"{k} = {v:g}" for k, v in self.estimator_params]
        return ", ".join(words) or "as shipped"

    def cli_flags(self) -> list[str]:
        flags = [flag for flag, on in (("--no-breathing", self.breathing), ("--no-creep", self.creep),
                                       ("--no-quantisation", self.quantize_encoders),
                                       ("--linear-tissue", self.stiffening), ("--no-friction", self.friction),
                                       ("--no-explore", self.explore), ("--no-identification", self.identification),
                                       ("--linear-open-loop", self.rigid_open_loop),
                                       ("--no-feedforward", self.feedforward),
                                       ("--no-move-hysteresis", self.move_hysteresis)) if not on]
        if self.min_singular_value is not None:
            flags += ["--min-singular-value", f"{self.min_singular_value:g}"]
        for k, v in self.estimator_params:
            flags += ["--estimator-param", f"{k}={v:g}"]
        return flags

    def as_dict(self) -> dict:
        return {"breathing": self.breathing, "creep": self.creep, "quantize_encoders": self.quantize_encoders,
                "stiffening": self.stiffening, "friction": self.friction, "explore": self.explore,
                "identification": self.identification, "rigid_open_loop": self.rigid_open_loop,
                "feedforward": self.feedforward, "move_hysteresis": self.move_hysteresis,
                "min_singular_value": self.min_singular_value, "estimator_params": dict(self.estimator_params)}


BASELINE = Conditions()


def add_arguments(parser) -> None:
    """The conditions' flags on a study's command."""
    g = parser.add_argument_group("conditions (ablations: turn an effect off)")
    g.add_argument("--no-breathing", action="store_true", help="no physiological motion of the tissue")
    g.add_argument("--no-creep", action="store_true", help="no creep of the tissue's rest points")
    g.add_argument("--no-quantisation", action="store_true", help="exact encoders (no quantisation)")
    g.add_argument("--linear-tissue", action="store_true", help="no stiffening with deflection")
    g.add_argument("--no-friction", action="store_true", help="no friction on the probe's shaft")
    g.add_argument("--no-explore", action="store_true", help="no FREE sweep by the hand before the moves")
    g.add_argument("--no-identification", action="store_true",
                   help="refuse a move J cannot take at once (no identification motion first)")
    g.add_argument("--linear-open-loop", action="store_true",
                   help="the open loop of the paper (Eq. 4) instead of the rigid-probe model")
    g.add_argument("--no-feedforward", action="store_true",
                   help="the closed loop without the feed-forward of the tissue's motion")
    g.add_argument("--no-move-hysteresis", action="store_true",
                   help="a closed-loop move under way stops ILL_CONDITIONED at the refusal threshold itself "
                        "(targeting.closed_loop_singular_value_ratio = 1)")
    g.add_argument("--min-singular-value", type=float_in(0.0, 1e3, lo_open=True), help="J's refusal threshold (default: the controller's)")
    g.add_argument("--estimator-param", action="append", default=[], metavar="NAME=VALUE",
                   help="an estimator parameter on top of the paper's (repeatable), e.g. alpha=0.05")


def from_arguments(args) -> Conditions:
    params = {}
    for item in args.estimator_param:
        name, sep, value = item.partition("=")
        try:
            params[name.strip()] = float(value)
        except ValueError:
            sep = ""
        if not sep or not name.strip():
            raise ValueError(f"--estimator-param: expected NAME=VALUE with a number (got {item!r})")
    return Conditions(breathing=not args.no_breathing, creep=not args.no_creep,
                      quantize_encoders=not args.no_quantisation, stiffening=not args.linear_tissue,
                      friction=not args.no_friction, explore=not args.no_explore,
                      identification=not args.no_identification, rigid_open_loop=not args.linear_open_loop,
                      feedforward=not args.no_feedforward, move_hysteresis=not args.no_move_hysteresis,
                      min_singular_value=args.min_singular_value, estimator_params=tuple(params.items()))


def from_flags(flags) -> Conditions:
    """Conditions from their command-line flags (Conditions.cli_flags()), e.g. a sweep's
    protocol.conditions = ["--no-breathing", "--min-singular-value", "0.02"]."""
    import argparse

    if isinstance(flags, str) or not all(isinstance(f, str) for f in flags):
        raise ValueError(f"conditions: expected a list of flags (got {flags!r})")

    class _Parser(argparse.ArgumentParser):
        def error(self, message):  # a ValueError naming the flag, not an exit
            raise ValueError(f"conditions: {message}")

    parser = _Parser(add_help=False)
    add_arguments(parser)
    return from_arguments(parser.parse_args(list(flags)))
