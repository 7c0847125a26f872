"""Perception of point clouds: ``scene.perceive`` turns one depth frame into the floor,
walls, table tops, objects and obstacles (agm.runtime.messages.percept), built on plane,
sphere and cylinder fits (``fitting``) and small geometry (``geometry``); ``service`` puts
it on Zenoh; ``synthetic`` renders rooms without SAPIEN for tests and benchmarks.

Knows nothing about grammars or world models: everything works on numpy (N, 3) arrays.
"""
