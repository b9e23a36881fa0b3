"""Where built artefacts are cached between runs (the default k-NN examples, convex pieces of
imported meshes): ``$ROCKGRASP_CACHE`` or ``~/.cache/rockgrasp-drake``."""

import os
from pathlib import Path


def cache_dir() -> Path:
    """Where built indexes live: ``$ROCKGRASP_CACHE`` or ``~/.cache/rockgrasp-drake``."""
    env = os.environ.get("ROCKGRASP_CACHE")
    return Path(env) if env else Path.home() / ".cache" / "rockgrasp-drake"
