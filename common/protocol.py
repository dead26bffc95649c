"""The paper's geometric protocol: the object's cube, the camera sphere and the field of view."""
from __future__ import annotations

RADIUS = 0.8
"""Radius of the camera sphere around the origin."""
FOV_DEG = 60.0
"""Field of view of every camera, degrees."""
CUBE_HALF = 0.4
"""Half the side of the cube [-0.4, 0.4]^3 that holds every object."""
