"""Perception of point clouds: ``scene.perceive`` turns one depth frame into the floor,
walls, table tops, objects and obstacles (``percept``), built on plane, sphere and
cylinder fits (``fitting``) and small geometry (``geometry``); ``wire`` and
``service`` put it on Zenoh.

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
