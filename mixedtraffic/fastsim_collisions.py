"""Road.step's pairwise collision checks for :mod:`mixedtraffic.fastsim`.

Two stages decide which pairs get highway-env's exact polygon test:

1. **sort and sweep, then highway-env's spherical pre-check**: the pairs whose x coordinates are
   within a radius slightly larger than any pair's pre-check radius (found from the positions
   sorted by x, so that none is missed), then exactly highway-env's own test (``_is_colliding``:
   centre distance <= mean diagonal + speed * dt, with the same operations), which must be
   reproduced exactly since a pair it keeps may get an impact even when it does not intersect;
2. **exact early-out**: a pair whose rectangles are apart, now and after one frame of relative
   motion, by more than ``MARGIN`` along the first vehicle's longitudinal or lateral axis (both
   are edge normals of its rectangle, two of the eight axes of highway-env's separating-axis test)
   is one for which ``are_polygons_intersecting`` returns (False, False, None), so
   ``handle_collisions`` does nothing. The bound is computed with the true extents of the second
   rectangle on that axis; ``MARGIN`` (1e-6 m) is orders of magnitude above the rounding of
   either computation, so the shortcut never changes a result. This removes the side-by-side
   pairs of adjacent lanes, which pass the spherical test most frames.

Both stages are the compiled :func:`~mixedtraffic.fastsim_kernels.collision_pairs` (re-exported
here), which FastRoad runs in the same kernel call as the step.
Only the pairs left get :func:`polygons_intersecting`, highway-env's separating-axis test on the
8 edge normals, with the same float operations (compiled; on Python floats for objects with their
own ``polygon``).
"""

from __future__ import annotations

import math
from typing import Any

import numpy as np
from highway_env.vehicle.objects import RoadObject

from mixedtraffic.fastsim_kernels import MARGIN, collision_pairs, polygon_tests

__all__ = ["MARGIN", "collision_pairs", "polygons_intersecting"]


def polygons_intersecting(
    everyone: list[Any],
    first: np.ndarray,
    second: np.ndarray,
    dt: float,
    motion: tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray, np.ndarray] | None = None,
) -> list[tuple[bool, bool, np.ndarray | None]]:
    """``vehicle._is_colliding(other, dt)``'s polygon test for the pairs (first, second) of ``everyone``.

    highway_env.utils.are_polygons_intersecting on each object's polygon displaced by
    ``velocity * dt``, with the same float operations in the same order: for each pair, whether
    the rectangles intersect, whether they will within ``dt``, and the translation that separates
    them (None unless they will).

    ``motion``: the positions (m, 2) [m], ``np.cos(heading)``, ``np.sin(heading)``, speeds [m/s]
    and sizes (3, m) of ``everyone``, if the caller has them; then, when every object of the
    pairs has ``RoadObject.polygon``, the compiled :func:`~mixedtraffic.fastsim_kernels.polygon_tests`
    builds the rectangles from them. Otherwise each object's own ``polygon()``, on Python floats.
    """
    first_list, second_list = first.tolist(), second.tolist()
    if motion is not None and all(
        type(everyone[k]).polygon is RoadObject.polygon for k in set(first_list) | set(second_list)
    ):
        points, cos, sin, speed, size = motion
        now, soon, translation = polygon_tests(points, cos, sin, speed, size, first, second, dt)
        return [
            (a, b, translation[k] if b else None)
            for k, (a, b) in enumerate(zip(now.tolist(), soon.tolist(), strict=True))
        ]
    corners: dict[int, tuple[list[float], list[float]]] = {}
    displacement: dict[int, tuple[float, float]] = {}
    for k in set(first_list) | set(second_list):
        o = everyone[k]
        polygon = o.polygon()[:4]
        corners[k] = (polygon[:, 0].tolist(), polygon[:, 1].tolist())
        dx, dy = (o.velocity * dt).tolist()
        displacement[k] = (dx, dy)
    return [
        _separating_axes(corners[i], corners[j], displacement[i], displacement[j])
        for i, j in zip(first_list, second_list, strict=True)
    ]


def _separating_axes(
    a: tuple[list[float], list[float]],
    b: tuple[list[float], list[float]],
    displacement_a: tuple[float, float],
    displacement_b: tuple[float, float],
) -> tuple[bool, bool, np.ndarray | None]:
    """highway_env.utils.are_polygons_intersecting, on the 4 corners of each rectangle."""
    ax, ay = a
    bx, by = b
    rvx, rvy = displacement_a[0] - displacement_b[0], displacement_a[1] - displacement_b[1]
    intersecting = will_intersect = True
    min_distance = math.inf
    axis = (0.0, 0.0)
    for px, py in (a, b):
        for k in range(4):
            following = (k + 1) % 4
            nx, ny = -py[following] + py[k], px[following] - px[k]
            norm = math.sqrt(nx * nx + ny * ny)  # np.linalg.norm
            nx, ny = nx / norm, ny / norm
            projected_a = [ax[q] * nx + ay[q] * ny for q in range(4)]
            projected_b = [bx[q] * nx + by[q] * ny for q in range(4)]
            min_a, max_a, min_b, max_b = min(projected_a), max(projected_a), min(projected_b), max(projected_b)
            if (min_b - max_a if min_a < min_b else min_a - max_b) > 0:
                intersecting = False
            velocity_projection = nx * rvx + ny * rvy
            if velocity_projection < 0:
                min_a += velocity_projection
            else:
                max_a += velocity_projection
            distance = min_b - max_a if min_a < min_b else min_a - max_b
            if distance > 0:
                will_intersect = False
            if not intersecting and not will_intersect:
                return False, False, None
            if abs(distance) < min_distance:
                min_distance = abs(distance)
                dx = (((ax[0] + ax[1]) + ax[2]) + ax[3]) / 4 - (((bx[0] + bx[1]) + bx[2]) + bx[3]) / 4
                dy = (((ay[0] + ay[1]) + ay[2]) + ay[3]) / 4 - (((by[0] + by[1]) + by[2]) + by[3]) / 4
                axis = (nx, ny) if dx * nx + dy * ny > 0 else (-nx, -ny)
    if not will_intersect:
        return intersecting, False, None
    return intersecting, True, np.array([min_distance * axis[0], min_distance * axis[1]])
