"""Physical-rain parameter records: one draw per sample (`PhysicalRainParams`).

And what each field accepts (`VALID_RANGES`, `field_range`), with its defaults.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from types import MappingProxyType

from torch import Tensor

from rainaug.core.params import ParamRecord
from rainaug.physical.rainfall import RAIN_CLASSES

FIELD_HELP = {
    "rain_rate": "mm/h (> 0)",
    "exposure": "seconds (> 0)",
    "wind": "lateral wind in m/s, + to the right",
    "speed_kmh": "the camera's forward speed in km/h (>= 0)",
    "drop_gain": "drop radiance over the light a drop sees, estimated from the image (>= 0)",
    "airlight": "airlight over the image's horizon sky (1: as estimated; in [0, 3])",
    "visibility": "fog visibility in metres (> 0; inf: no fog)",
    "wetness": "how wet the road is, 0 (dry) to 1 (soaked)",
    "puddles": "the share of the road under standing water, in [0, 1]",
}


@dataclass(frozen=True)
class PhysicalRainParams(ParamRecord):
    """One physical-rain draw: every field ``(B,)`` on the CPU; ``seed`` (int64) fixes the drops.

    Fields: ``rain_rate`` (mm/h), ``exposure`` (s), ``wind`` (m/s, + right), ``speed_kmh``
    (forward), ``drop_gain``, ``airlight``, ``visibility`` (m, inf: no fog), ``wetness``,
    ``puddles`` (the wet road, `rainaug.physics.wet_road`), ``seed``.
    """

    rain_rate: Tensor
    exposure: Tensor
    wind: Tensor
    speed_kmh: Tensor
    drop_gain: Tensor
    airlight: Tensor
    visibility: Tensor
    wetness: Tensor
    puddles: Tensor
    seed: Tensor

    INTEGER_FIELDS = frozenset({"seed"})


Range = float | tuple[float, float]

# What each field accepts: (lowest, highest, whether the lowest is allowed).
VALID_RANGES = {
    "rain_rate": (0.0, math.inf, False),
    "exposure": (0.0, 1.0, False),
    "wind": (-50.0, 50.0, True),
    "speed_kmh": (0.0, 300.0, True),
    "drop_gain": (0.0, 10.0, True),
    "airlight": (0.0, 3.0, True),
    "visibility": (0.0, math.inf, False),
    "wetness": (0.0, 1.0, True),
    "puddles": (0.0, 1.0, True),
}

# The defaults a draw takes for what is not given (exposure: the camera's).
DEFAULT_RANGES = MappingProxyType(
    {
        "wind": (-3.0, 3.0),
        "speed_kmh": 0.0,
        "drop_gain": (1.0, 1.3),
        "airlight": (0.95, 1.1),
        "visibility": math.inf,
        "wetness": 0.0,
        "puddles": (0.0, 0.3),
    }
)

# A road it has rained on a while: the wet road of the grammar's ``physical-wet:``, of
# ``rainaug synth --wet`` and of `rainaug.RainyConditions(wet=True)`.
WET_ROAD = MappingProxyType({"wetness": (0.7, 1.0), "puddles": (0.0, 0.3)})


def field_range(name: str, value: object) -> tuple[float, float]:
    """A number or a ``(min, max)`` pair as a checked range of the field ``name``."""
    if isinstance(value, str) and name == "rain_rate":
        if value not in RAIN_CLASSES:
            raise ValueError(
                f"rain_rate: expected mm/h or a class of {list(RAIN_CLASSES)}, got {value!r}"
            )
        return RAIN_CLASSES[value]
    pair = (value, value) if isinstance(value, int | float) else value
    if isinstance(pair, bool) or not isinstance(pair, tuple | list) or len(pair) != 2:
        raise TypeError(f"{name}: expected a number or a (min, max) pair, got {value!r}")
    low, high = pair
    if any(isinstance(v, bool) or not isinstance(v, int | float) for v in pair):
        raise TypeError(f"{name}: expected numbers, got {value!r}")
    least, most, closed = VALID_RANGES[name]
    inside = (low >= least if closed else low > least) and high <= most and low <= high
    infinite_ok = name == "visibility" and low == high == math.inf
    if not (inside and (math.isfinite(high) or infinite_ok)):  # NaN fails every comparison
        bracket = "[" if closed else "("
        raise ValueError(
            f"{name}: expected {FIELD_HELP[name]}, min <= max in {bracket}{least}, {most}], "
            f"got {value!r}"
        )
    return float(low), float(high)
