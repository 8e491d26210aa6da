"""Road.step's pairwise collision checks for :mod:`mixedtraffic.sim.fast_road`.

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

Both stages are the compiled :func:`~mixedtraffic.sim.kernels.collision_pairs` (re-exported
here), which FastRoad runs in the same kernel call as the step.
Only the pairs left get :func:`polygons_intersecting`, highway-env's separating-axis test on the
8 edge normals, with the same float operations, compiled (objects with their own ``polygon``
give their corners to the same compiled test).
"""

from __future__ import annotations

from typing import Any

import numpy as np
from highway_env.vehicle.objects import RoadObject

from mixedtraffic.sim.kernels import MARGIN, collision_pairs, polygon_tests, separating_axes

__all__ = ["MARGIN", "collision_pairs", "polygons_intersecting"]


def polygons_intersecting(
    everyone: list[Any],
    first: np.ndarray,
    second: np.ndarray,
    dt: float,
    motion: tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray, np.ndarray] | None = None,
) -> list[tuple[bool, bool, np.ndarray | None]]:
    """``vehicle._is_colliding(other, dt)``'s polygon test for the pairs (first, second) of
    ``everyone``.

    highway_env.utils.are_polygons_intersecting on each object's polygon displaced by
    ``velocity * dt``, with the same float operations in the same order: for each pair, whether
    the rectangles intersect, whether they will within ``dt``, and the translation that separates
    them (None unless they will).

    ``motion``: the positions (m, 2) [m], ``np.cos(heading)``, ``np.sin(heading)``, speeds [m/s]
    and sizes (3, m) of ``everyone``, if the caller has them; then, when every object of the
    pairs has ``RoadObject.polygon``, the compiled :func:`~mixedtraffic.sim.kernels.polygon_tests`
    builds the rectangles from them. Otherwise each object's own ``polygon()`` goes through the
    same compiled separating-axis test (:func:`~mixedtraffic.sim.kernels.separating_axes`).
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
    corners: dict[int, np.ndarray] = {}
    displacement: dict[int, tuple[float, float]] = {}
    for k in set(first_list) | set(second_list):
        o = everyone[k]
        corners[k] = np.ascontiguousarray(o.polygon()[:4].T, dtype=float)  # (2, 4)
        dx, dy = (o.velocity * dt).tolist()
        displacement[k] = (dx, dy)
    results = []
    for i, j in zip(first_list, second_list, strict=True):
        rvx, rvy = displacement[i][0] - displacement[j][0], displacement[i][1] - displacement[j][1]
        intersecting, will_intersect, tx, ty = separating_axes(corners[i], corners[j], rvx, rvy)
        results.append(
            (
                bool(intersecting),
                bool(will_intersect),
                np.array([tx, ty]) if will_intersect else None,
            )
        )
    return results
