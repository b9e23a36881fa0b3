"""What the pile objects are made of and look like: friction, densities and colours.

A rock draws a type (granite, limestone, sandstone, basalt) that sets its density range
(``docs/robot_facts.md`` §4: 2200–3000 kg/m³) and a natural grey/brown base colour, jittered per
rock. Rock friction is the suggested rock–rock value μs 0.6 / μk 0.5; a user's mesh gets the same
unless told otherwise. Household objects are cartons/cans (150–800 kg/m³, see
:mod:`.household`) with friction 0.5 / 0.4, in bright colours.
"""

from __future__ import annotations

from collections.abc import Sequence

import numpy as np

__all__ = [
    "REGULAR_FRICTION",
    "ROCK_FRICTION",
    "ROCK_TYPES",
    "regular_colour",
    "rock_colour",
]

ROCK_FRICTION: tuple[float, float] = (0.6, 0.5)
"""Rock–rock (static, dynamic) friction, ``docs/robot_facts.md`` §4 "Suggested Drake values"."""

REGULAR_FRICTION: tuple[float, float] = (0.5, 0.4)
"""Cardboard/plastic household objects (static, dynamic)."""

# Rock type -> (density range kg/m^3 [docs/robot_facts.md §4], base RGB).
ROCK_TYPES: dict[str, tuple[tuple[float, float], tuple[float, float, float]]] = {
    "granite": ((2600.0, 2700.0), (0.58, 0.55, 0.53)),
    "limestone": ((2300.0, 2700.0), (0.74, 0.71, 0.63)),
    "sandstone": ((2200.0, 2800.0), (0.70, 0.56, 0.40)),
    "basalt": ((2800.0, 3000.0), (0.30, 0.30, 0.31)),
}

_REGULAR_COLOURS = (
    (0.85, 0.15, 0.15),
    (0.10, 0.45, 0.85),
    (0.95, 0.75, 0.10),
    (0.15, 0.65, 0.30),
    (0.90, 0.45, 0.10),
    (0.60, 0.25, 0.75),
    (0.10, 0.70, 0.75),
    (0.90, 0.35, 0.60),
)


def rock_colour(rng: np.random.Generator, base: Sequence[float]) -> tuple[float, ...]:
    """RGBA of a rock: ``base`` RGB with a random brightness (±15 %) and tint (±0.03)."""
    brightness = rng.uniform(0.85, 1.15)
    tint = rng.uniform(-0.03, 0.03, size=3)
    rgb = np.clip(np.asarray(base) * brightness + tint, 0.05, 0.95)
    return (float(rgb[0]), float(rgb[1]), float(rgb[2]), 1.0)


def regular_colour(rng: np.random.Generator) -> tuple[float, ...]:
    """RGBA of a household object: one of eight bright colours, jittered by ±0.05."""
    base = np.asarray(_REGULAR_COLOURS[int(rng.integers(len(_REGULAR_COLOURS)))])
    rgb = np.clip(base + rng.uniform(-0.05, 0.05, size=3), 0.0, 1.0)
    return (float(rgb[0]), float(rgb[1]), float(rgb[2]), 1.0)
