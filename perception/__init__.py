"""Geometric perception helpers (plane, sphere and cylinder fitting on point clouds).

Knows nothing about grammars or world models: everything works on numpy (N, 3) arrays.
"""
from .fitting import (
    Cylinder,
    Plane,
    Sphere,
    fit_cylinder,
    fit_plane,
    fit_sphere,
    segment_planes,
)

__all__ = [
    "Cylinder",
    "Plane",
    "Sphere",
    "fit_cylinder",
    "fit_plane",
    "fit_sphere",
    "segment_planes",
]
