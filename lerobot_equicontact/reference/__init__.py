"""Reference-frame providers: where G-CompACT's GCEV is anchored.

One interface (:class:`ReferenceProvider`) for the simulator, the full pipeline and real robots.
"""

from .base import ReferenceEstimate, ReferenceProvider, SceneObservation

__all__ = ["ReferenceEstimate", "ReferenceProvider", "SceneObservation"]
