"""Random patient populations, unlike the shipped scenarios: a claim measured on the shipped files only
might be tuned to them, so the studies also run on patients drawn from wide ranges.

>>> from freewrist import scenarios
>>> from freewrist.experiments import population
>>> raw = population.random_patient_data(7)          # a raw scenario dict (as scenarios.read_raw gives)
>>> patient = scenarios.build(raw, "random patient 7")

Each patient (deterministic in its seed, independent of any global random state):

- 1-3 wall rings between the orifice and 1 cm short of the tip, each with its own lateral stiffness
  (both principal values log-uniform in 150-1500 N/m, so anisotropic by a random ratio), principal axes
  turned by a random angle (-90..90 deg), sometimes stiffening with deflection (as foam or collagen does);
- with or without a tip contact (a cervix- or prostate-like spring with a lateral barrier: the tip's
  mobility), stiffnesses in the same range;
- breathing: a peak amplitude 0-2 mm in a random direction of the patient frame, 0.15-0.4 Hz, random
  phase, felt by each element with its own gain (the tip contact in full);
- creep on each element (or none), time constant, relaxed fraction and drift cap drawn per element;
- the orifice 0.17-0.23 m from W along the probe (so 2-8 cm of probe inside), the probe's weight and
  shaft friction drawn too.

The ranges are arguments: ``random_patient_data(seed, rings=(1, 3), stiffness_n_m=(150, 1500), ...)``.
"""

from __future__ import annotations

import math

import numpy as np

from .. import _core as core

__all__ = ["random_patient_data", "RANGES"]

#: The default ranges (units as the keyword names say).
RANGES = {
    "rings": (1, 3),
    "stiffness_n_m": (150.0, 1500.0),
    "breathing_amplitude_m": (0.0, 0.002),
    "breathing_frequency_hz": (0.15, 0.4),
    "creep_time_constant_s": (5.0, 60.0),
    "creep_fraction": (0.2, 0.7),
    "creep_max_drift_m": (0.005, 0.02),
    "wrist_to_origin_m": (0.17, 0.23),
}

# The deepest ring stays this far short of the tip (a ring at the tip is a tip contact).
RING_CLEARANCE_FROM_TIP_M = 0.01
# The tip contact's barrier: as stiff as the shipped cervix's, stable in the 1 ms explicit coupling.
BARRIER_STIFFNESS_N_M = 2.0e4


def _log_uniform(rng, lo: float, hi: float) -> float:
    return float(np.exp(rng.uniform(np.log(lo), np.log(hi))))


def _creep(rng, ranges) -> dict:
    return {"time_constant_s": float(rng.uniform(*ranges["creep_time_constant_s"])),
            "fraction": float(rng.uniform(*ranges["creep_fraction"])),
            "max_drift_m": float(rng.uniform(*ranges["creep_max_drift_m"]))}


def random_patient_data(seed: int, *, rings=None, stiffness_n_m=None, tip_contact: bool | None = None,
                        breathing_amplitude_m=None, breathing_frequency_hz=None, creep: bool | None = None,
                        wrist_to_origin_m=None, probe_length_m: float | None = None) -> dict:
    """A random patient as raw scenario data (``scenarios.build(raw, name)`` accepts it).

    Ranges default to :data:`RANGES`; ``tip_contact`` and ``creep`` None: drawn (one chance in two;
    creep then per element, two chances in three). ``probe_length_m``: default ApolloModel's.
    """
    ranges = dict(RANGES)
    for key, value in (("rings", rings), ("stiffness_n_m", stiffness_n_m),
                       ("breathing_amplitude_m", breathing_amplitude_m),
                       ("breathing_frequency_hz", breathing_frequency_hz), ("wrist_to_origin_m", wrist_to_origin_m)):
        if value is not None:
            lo, hi = value
            if not (math.isfinite(lo) and math.isfinite(hi) and 0 <= lo <= hi):
                raise ValueError(f"random_patient_data: {key}: must be a range 0 <= lo <= hi (got {value!r})")
            ranges[key] = (lo, hi)
    if not (1 <= ranges["rings"][0] <= ranges["rings"][1]):
        raise ValueError(f"random_patient_data: rings: must be a range 1 <= lo <= hi (got {ranges['rings']!r})")
    if ranges["stiffness_n_m"][0] <= 0:
        raise ValueError("random_patient_data: stiffness_n_m: must be > 0")
    length = core.ApolloModel().probe_length if probe_length_m is None else float(probe_length_m)

    rng = np.random.default_rng(seed)
    wrist_to_origin = float(rng.uniform(*ranges["wrist_to_origin_m"]))
    tip_depth = length - wrist_to_origin
    if tip_depth <= RING_CLEARANCE_FROM_TIP_M:
        raise ValueError(f"random_patient_data: wrist_to_origin_m: the probe ({length} m) must reach"
                         f" {RING_CLEARANCE_FROM_TIP_M} m past the orifice")
    with_contact = bool(rng.uniform() < 0.5) if tip_contact is None else bool(tip_contact)
    creep_chance = (2.0 / 3.0 if creep is None else float(bool(creep)))

    # Breathing: a peak amplitude in a random direction of the patient frame.
    amplitude = float(rng.uniform(*ranges["breathing_amplitude_m"]))
    direction = rng.normal(size=3)
    direction /= np.linalg.norm(direction)
    # The probe's mass properties are the robot's (ApolloModel.probe, one mass
    # model), not the patient's: these two draws are no longer used, and kept so
    # that a seed still draws the same patient as before.
    rng.uniform(0.15, 0.35), rng.uniform(0.05, 0.10)
    raw = {
        "scenario": {"name": f"random_patient_{seed}",
                     "description": f"random patient {seed}: rings, tip contact, breathing and creep drawn"
                                    " (freewrist.experiments.population)",
                     "clinical_use": "robustness studies: a population unlike the shipped scenarios"},
        "frame": {"wrist_to_origin_m": wrist_to_origin},
        "workspace": {"cone_half_angle_deg": 20.0, "max_depth_m": float(tip_depth + 0.05),
                      "tip_mobility_radius_m": 0.0},
        "probe": {"weight_on_tissue": "moment", "source": "ApolloModel.probe"},
        "friction": {"coulomb_n": float(rng.uniform(0.1, 1.0)), "normal_coefficient": float(rng.uniform(0.0, 0.1))},
        "breathing": {"amplitude_m": (amplitude * direction).tolist(),
                      "frequency_hz": float(rng.uniform(*ranges["breathing_frequency_hz"])),
                      "phase_rad": float(rng.uniform(0.0, 2.0 * np.pi))},
        "ring": [],
    }

    n_rings = int(rng.integers(ranges["rings"][0], ranges["rings"][1] + 1))
    deepest = min(0.04, tip_depth - RING_CLEARANCE_FROM_TIP_M)
    depths = [0.0] + sorted(float(d) for d in rng.uniform(0.005, max(deepest, 0.005), size=n_rings - 1))
    for i, depth in enumerate(depths):
        k_a, k_b = (_log_uniform(rng, *ranges["stiffness_n_m"]) for _ in range(2))
        ring = {"name": f"ring_{i}", "position_m": [0.0, min(depth, deepest), 0.0],
                "stiffness_n_m": [k_a, 0.0, k_b], "principal_angle_deg": float(rng.uniform(-90.0, 90.0)),
                "breathing_gain": float(rng.uniform(0.0, 0.6))}
        if rng.uniform() < 0.3:
            ring["stiffening_length_m"] = float(rng.uniform(0.008, 0.03))
        if rng.uniform() < creep_chance:
            ring["creep"] = _creep(rng, ranges)
        raw["ring"].append(ring)

    if with_contact:
        radius = float(rng.uniform(0.008, 0.015))
        k_lat = [_log_uniform(rng, *ranges["stiffness_n_m"]) for _ in range(2)]
        contact = {"name": "tip_contact", "position_m": [0.0, float(tip_depth), 0.0],
                   "stiffness_n_m": [k_lat[0], _log_uniform(rng, *ranges["stiffness_n_m"]), k_lat[1]],
                   "principal_angle_deg": float(rng.uniform(-90.0, 90.0)),
                   "barrier_radius_m": radius, "barrier_stiffness_n_m": BARRIER_STIFFNESS_N_M,
                   "barrier": "lateral", "breathing_gain": 1.0}
        if rng.uniform() < creep_chance:
            contact["creep"] = _creep(rng, ranges)
        raw["point_contact"] = [contact]
        raw["workspace"]["tip_mobility_radius_m"] = radius
    return raw
