"""Random generators derived from a run's seed and a work item's key.

Every random draw in the product comes from :func:`rng_for`, so the same seed gives the same pile,
the same noise and the same choices, whatever ran before it and in whatever process it runs.
"""

from __future__ import annotations

import zlib

import numpy as np


def key_to_int(key: str | int) -> int:
    """A stable non-negative integer for a key (Python's ``hash`` is salted per process)."""
    if isinstance(key, int):
        if key < 0:
            raise ValueError(f"seed keys must be non-negative, got {key}")
        return key
    return zlib.crc32(key.encode("utf-8"))


def rng_for(seed: int, *key: str | int) -> np.random.Generator:
    """A generator for ``(seed, *key)``: e.g. ``rng_for(0, "pile", "shapes")``."""
    return np.random.default_rng([key_to_int(seed), *(key_to_int(k) for k in key)])
