"""Road.step's pairwise collision checks for :mod:`mixedtraffic.fastsim`, as arrays.

Two stages decide which pairs get highway-env's exact polygon test:

1. **sort and sweep**: the pairs within highway-env's own spherical pre-check radius
   (``_is_colliding``: centre distance <= mean diagonal + speed * dt), found from the positions
   sorted by x, with a radius slightly larger than any pair's so that none is missed;
2. **exact early-out**: a pair whose rectangles are apart, now and after one frame of relative
   motion, by more than ``MARGIN`` along the first vehicle's longitudinal or lateral axis (both
   are edge normals of its rectangle, two of the eight axes of highway-env's separating-axis test)
   is one for which ``are_polygons_intersecting`` returns (False, False, None), so
   ``handle_collisions`` does nothing. The bound is computed with the true extents of the second
   rectangle on that axis; ``MARGIN`` (1e-6 m) is orders of magnitude above the rounding of
   either computation, so the shortcut never changes a result. This removes the side-by-side
   pairs of adjacent lanes, which pass the spherical test most frames.

Only the pairs left get :func:`polygons_intersecting`, highway-env's separating-axis test on the
8 edge normals, with the same float operations, for all of them at once.
"""

from __future__ import annotations

from typing import Any

import numpy as np

__all__ = ["MARGIN", "candidate_pairs", "polygons_intersecting"]

MARGIN = 1e-6
"""[m] Separation beyond which a pair is skipped without the polygon test."""


def candidate_pairs(
    points: np.ndarray,
    heading: np.ndarray,
    speed: np.ndarray,
    size: np.ndarray,
    n: int,
    dt: float,
) -> tuple[np.ndarray, np.ndarray]:
    """The pairs (first, second), first < second, first a vehicle, that need the polygon test.

    In Road.step's order (by first, then second).

    :param points: (m, 2) positions [m] of the vehicles then the objects
    :param heading: (m,) headings [rad]
    :param speed: (m,) speeds [m/s]
    :param size: (3, m) rows: diagonal, half length, half width [m]
    :param n: number of vehicles (the first n entries)
    :param dt: timestep [s]
    """
    m = points.shape[0]
    empty = np.zeros(0, dtype=np.intp)
    if m < 2:
        return empty, empty
    diagonal = size[0]
    x = points[:, 0]
    reach = (float(diagonal.max()) + max(float(speed.max()), 0.0) * dt) * (1 + 1e-9) + 1e-9
    order = np.argsort(x, kind="stable")
    xs = x[order]
    ends = np.searchsorted(xs, xs + reach, side="right")
    counts = ends - np.arange(1, m + 1)
    total = int(counts.sum())
    if total == 0:
        return empty, empty
    first = np.repeat(np.arange(m), counts)
    offsets = np.arange(total) - np.repeat(np.cumsum(counts) - counts, counts)
    a, b = order[first], order[first + 1 + offsets]
    i, j = np.minimum(a, b), np.maximum(a, b)
    keep = i < n  # objects never test each other
    if not keep.all():
        i, j = i[keep], j[keep]
    dx, dy = points[j, 0] - points[i, 0], points[j, 1] - points[i, 1]
    # highway-env's spherical pre-check, rejected pairs only (conservative: the polygon test decides)
    close = ~(np.sqrt(dx * dx + dy * dy) > (diagonal[i] + diagonal[j]) / 2 + speed[i] * dt)
    i, j, dx, dy = i[close], j[close], dx[close], dy[close]
    if i.size == 0:
        return empty, empty
    # exact early-out on the first rectangle's two axes
    cos, sin = np.cos(heading), np.sin(heading)
    ca, sa, cb, sb = cos[i], sin[i], cos[j], sin[j]
    sin_d, cos_d = np.abs(sb * ca - cb * sa), np.abs(cb * ca + sb * sa)  # relative heading
    half_length, half_width = size[1], size[2]
    lb, wb = half_length[j], half_width[j]
    rx = (speed[i] * ca - speed[j] * cb) * dt  # relative displacement over dt
    ry = (speed[i] * sa - speed[j] * sb) * dt
    apart_long = np.abs(dx * ca + dy * sa) - np.abs(rx * ca + ry * sa) - half_length[i] - (lb * cos_d + wb * sin_d)
    apart_lat = np.abs(dy * ca - dx * sa) - np.abs(ry * ca - rx * sa) - half_width[i] - (lb * sin_d + wb * cos_d)
    test = ~(np.maximum(apart_long, apart_lat) > MARGIN)
    i, j = i[test], j[test]
    if i.size == 0:
        return empty, empty
    pairs = np.sort(i * m + j)
    return pairs // m, pairs % m


def polygons_intersecting(
    everyone: list[Any], points: np.ndarray, speed: np.ndarray, first: np.ndarray, second: np.ndarray, dt: float
) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """highway_env.utils.are_polygons_intersecting for the pairs (first, second), as arrays.

    The same separating-axis test on the 8 edge normals of the two rectangles, with the same
    operations: whether they intersect, whether they will within ``dt`` at constant velocity,
    and the translation (K, 2) [m] that separates them.
    """
    involved, local = np.unique(np.concatenate([first, second]), return_inverse=True)
    first, second = local[: first.size], local[first.size :]
    objects = [everyone[k] for k in involved.tolist()]
    heading = np.array([float(o.heading) for o in objects])
    size = np.array([[o.LENGTH, o.WIDTH] for o in objects], dtype=float)
    corner_x = np.stack([-size[:, 0] / 2, -size[:, 0] / 2, +size[:, 0] / 2, +size[:, 0] / 2], axis=1)
    corner_y = np.stack([-size[:, 1] / 2, +size[:, 1] / 2, +size[:, 1] / 2, -size[:, 1] / 2], axis=1)
    c, s = np.cos(heading)[:, None], np.sin(heading)[:, None]
    x = c * corner_x + (-s) * corner_y + points[involved, 0, None]  # RoadObject.polygon, (k, 4)
    y = s * corner_x + c * corner_y + points[involved, 1, None]
    speed = speed[involved]
    vx, vy = speed * c[:, 0] * dt, speed * s[:, 0] * dt  # velocity * dt
    ax, ay, bx, by = x[first], y[first], x[second], y[second]  # (K, 4)
    normals_x, normals_y = [], []
    following = np.array([1, 2, 3, 0])
    for px, py in ((ax, ay), (bx, by)):
        nx = -py[:, following] + py
        ny = px[:, following] - px
        norm = np.sqrt(nx * nx + ny * ny)
        normals_x.append(nx / norm)
        normals_y.append(ny / norm)
    nx, ny = np.concatenate(normals_x, axis=1), np.concatenate(normals_y, axis=1)  # (K, 8)
    proj_a = ax[:, None, :] * nx[:, :, None] + ay[:, None, :] * ny[:, :, None]  # (K, 8, 4)
    proj_b = bx[:, None, :] * nx[:, :, None] + by[:, None, :] * ny[:, :, None]
    min_a, max_a = proj_a.min(axis=2), proj_a.max(axis=2)
    min_b, max_b = proj_b.min(axis=2), proj_b.max(axis=2)

    def interval_distance(lo_a: np.ndarray, hi_a: np.ndarray) -> np.ndarray:
        return np.where(lo_a < min_b, min_b - hi_a, lo_a - max_b)

    intersecting = ~np.any(interval_distance(min_a, max_a) > 0, axis=1)
    projection = nx * (vx[first] - vx[second])[:, None] + ny * (vy[first] - vy[second])[:, None]
    min_a = np.where(projection < 0, min_a + projection, min_a)
    max_a = np.where(projection < 0, max_a, max_a + projection)
    distance = interval_distance(min_a, max_a)
    will_intersect = ~np.any(distance > 0, axis=1)
    best = np.argmin(np.abs(distance), axis=1)  # first minimum, as the strict '<' update
    rows = np.arange(first.size)
    min_distance = np.abs(distance)[rows, best]
    centre_x = (((ax[:, 0] + ax[:, 1]) + ax[:, 2]) + ax[:, 3]) / 4 - (((bx[:, 0] + bx[:, 1]) + bx[:, 2]) + bx[:, 3]) / 4
    centre_y = (((ay[:, 0] + ay[:, 1]) + ay[:, 2]) + ay[:, 3]) / 4 - (((by[:, 0] + by[:, 1]) + by[:, 2]) + by[:, 3]) / 4
    axis_x, axis_y = nx[rows, best], ny[rows, best]
    sign = np.where(centre_x * axis_x + centre_y * axis_y > 0, 1.0, -1.0)
    translation = np.stack([min_distance * (sign * axis_x), min_distance * (sign * axis_y)], axis=1)
    return intersecting, will_intersect, translation
