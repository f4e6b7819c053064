"""A dependency-free software renderer: body axes, rotor arms and recent path as an RGB array."""

from __future__ import annotations

import itertools

import numpy as np

from quad_env.sim.dynamics import QUAT
from quad_env.sim.rotations import quat_to_matrix

SIZE = 400
PIXELS_PER_METRE = 400.0
_AZ, _EL = np.deg2rad(-60.0), np.deg2rad(25.0)
# Orthographic camera: image right and up in world coordinates.
_RIGHT = np.array([-np.sin(_AZ), np.cos(_AZ), 0.0])
_UP = np.array([-np.sin(_EL) * np.cos(_AZ), -np.sin(_EL) * np.sin(_AZ), np.cos(_EL)])


def _project(points: np.ndarray, centre: np.ndarray) -> np.ndarray:
    rel = np.atleast_2d(points) - centre
    u = SIZE / 2 + PIXELS_PER_METRE * rel @ _RIGHT
    v = SIZE / 2 - PIXELS_PER_METRE * rel @ _UP
    return np.stack([u, v], axis=-1)


def _line(img: np.ndarray, a: np.ndarray, b: np.ndarray, colour, width: int = 2) -> None:
    n = int(max(abs(b[0] - a[0]), abs(b[1] - a[1]), 1.0)) + 1
    t = np.linspace(0.0, 1.0, n)[:, None]
    pts = np.rint(a + t * (b - a)).astype(int)
    for du in range(width):
        for dv in range(width):
            u, v = pts[:, 0] + du, pts[:, 1] + dv
            ok = (u >= 0) & (u < SIZE) & (v >= 0) & (v < SIZE)
            img[v[ok], u[ok]] = colour


def draw_frame(state: np.ndarray, ref_q: np.ndarray, trail: np.ndarray, arm: float) -> np.ndarray:
    """Frame of the vehicle at ``state`` (17,), its reference attitude ghosted, and the trail.

    The camera follows the vehicle; red, green and blue are the body x, y, z axes, light
    blue the reference body z axis, grey the rotor arms and dark grey the path.
    """
    img = np.full((SIZE, SIZE, 3), 255, dtype=np.uint8)
    centre = state[:3]
    # ground grid at the vehicle's altitude minus one metre gives a sense of motion
    base = np.floor(centre[:2] * 2) / 2
    for d in np.arange(-1.0, 1.01, 0.5):
        for k in range(2):
            p0 = np.array([base[0] - 1, base[1] - 1, centre[2] - 0.4])
            p1 = p0.copy()
            p0[k] = base[k] + d
            p1[k] = base[k] + d
            p1[1 - k] = base[1 - k] + 1
            a, b = _project(np.stack([p0, p1]), centre)
            _line(img, a, b, (225, 225, 225), 1)
    if trail.shape[0] > 1:
        pts = _project(trail, centre)
        for a, b in itertools.pairwise(pts):
            _line(img, a, b, (90, 90, 90), 1)
    rot = quat_to_matrix(state[QUAT])
    ref_rot = quat_to_matrix(ref_q)
    origin = _project(centre, centre)[0]
    tip = _project(centre + 0.35 * ref_rot[:, 2], centre)[0]
    _line(img, origin, tip, (150, 200, 255), 4)
    for sx, sy in ((1, 1), (-1, 1), (-1, -1), (1, -1)):
        end = centre + rot @ np.array([sx * arm, sy * arm, 0.0])
        a, b = _project(np.stack([centre, end]), centre)
        _line(img, a, b, (120, 120, 120), 3)
    for axis, colour in ((0, (220, 30, 30)), (1, (30, 160, 30)), (2, (30, 60, 220))):
        b = _project(centre + 0.3 * rot[:, axis], centre)[0]
        _line(img, origin, b, colour, 3)
    return img
