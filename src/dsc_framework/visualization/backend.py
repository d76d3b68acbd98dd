"""meshcat, imported lazily: the only import of meshcat in the package."""

from __future__ import annotations

import warnings
from typing import Any


def load_meshcat() -> Any:
    """meshcat, imported on first use (without the DeprecationWarning its
    server module emits under pyzmq >= 17)."""
    with warnings.catch_warnings():
        warnings.filterwarnings("ignore", message=r"zmq\.eventloop\.ioloop is deprecated", category=DeprecationWarning)
        import meshcat
        import meshcat.animation
        import meshcat.geometry
        import meshcat.path
        import meshcat.transformations
    return meshcat
