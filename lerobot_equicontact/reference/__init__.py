"""Reference-frame providers: where G-CompACT's GCEV is anchored.

One interface (:class:`ReferenceProvider`) for the simulator, the full pipeline and real robots.
Point-cloud providers are imported lazily (``RegistrationReference`` needs scipy,
``DiffEDFReference`` needs torch/e3nn): ``from lerobot_equicontact.reference import DiffEDFReference``.
"""

from .base import ReferenceEstimate, ReferenceProvider, SceneObservation

_LAZY = {
    "RegistrationReference": ".registration",
    "RegistrationConfig": ".registration",
    "DiffEDFReference": ".diffedf",
    "DiffEDFConfig": ".diffedf",
    "postprocess_candidates": ".postprocess",
    "resolve_yaw_symmetry": ".postprocess",
    "PlatformGeometry": ".template",
}


def __getattr__(name: str):
    if name in _LAZY:
        import importlib

        return getattr(importlib.import_module(_LAZY[name], __name__), name)
    raise AttributeError(f"module {__name__!r} has no attribute {name!r}")


__all__ = ["ReferenceEstimate", "ReferenceProvider", "SceneObservation", *_LAZY]
