"""Road.step's pairwise collision checks for :mod:`mixedtraffic.fastsim`, as arrays.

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

Only the pairs left get :func:`polygons_intersecting`, highway-env's separating-axis test on the
8 edge normals, with the same float operations, on Python floats (a handful of pairs per frame).
"""

from __future__ import annotations

import math
from typing import Any, NamedTuple

import numpy as np
from highway_env.vehicle.objects import RoadObject

__all__ = ["ALL_PAIRS_MAX", "MARGIN", "PairTable", "candidate_pairs", "pair_table", "polygons_intersecting"]

MARGIN = 1e-6
"""[m] Separation beyond which a pair is skipped without the polygon test."""


ALL_PAIRS_MAX = 64
"""Up to this many vehicles and objects, the pre-check runs on all pairs at once (one array op
each, cheaper than a sweep at this size); beyond, on the pairs a sort-and-sweep finds."""


class PairTable(NamedTuple):
    """All pairs (first < second, first a vehicle) of a set of vehicles and objects, in Road.step's order."""

    first: np.ndarray
    second: np.ndarray
    radius: np.ndarray  # (diagonal_first + diagonal_second) / 2 [m]


def pair_table(size: np.ndarray, n: int) -> PairTable | None:
    """The :class:`PairTable` of ``size`` (3, m) rows diagonal, half length, half width [m]; None if m is large."""
    m = size.shape[1]
    if m > ALL_PAIRS_MAX:
        return None
    first, second = np.triu_indices(m, 1)
    keep = first < n  # objects never test each other
    first, second = first[keep], second[keep]
    return PairTable(first, second, (size[0][first] + size[0][second]) / 2)


def candidate_pairs(
    points: np.ndarray,
    heading: np.ndarray,
    speed: np.ndarray,
    size: np.ndarray,
    n: int,
    dt: float,
    table: PairTable | None = None,
    lists: tuple[list[float], list[float], list[float], list[float], list[float]] | None = None,
) -> tuple[np.ndarray, np.ndarray]:
    """The pairs (first, second), first < second, first a vehicle, that need the polygon test.

    In Road.step's order (by first, then second).

    :param points: (m, 2) positions [m] of the vehicles then the objects
    :param heading: (m,) headings [rad]
    :param speed: (m,) speeds [m/s]
    :param size: (3, m) rows: diagonal, half length, half width [m]
    :param n: number of vehicles (the first n entries)
    :param dt: timestep [s]
    :param table: :func:`pair_table` of ``size`` (all pairs at once), or None (sort and sweep)
    :param lists: ``np.cos(heading)``, ``np.sin(heading)``, ``speed``, ``size[1]`` and ``size[2]`` as
        lists, if the caller has them
    """
    m = points.shape[0]
    empty = np.zeros(0, dtype=np.intp)
    if m < 2:
        return empty, empty
    x, y = points[:, 0], points[:, 1]
    if table is not None:
        i, j, radius = table
    else:
        diagonal = size[0]
        reach = (float(diagonal.max()) + max(float(speed.max()), 0.0) * dt) * (1 + 1e-9) + 1e-9
        order = x.argsort(kind="stable")
        xs = x[order]
        counts = xs.searchsorted(xs + reach, side="right") - np.arange(1, m + 1)  # followers in reach
        total = int(counts.sum())
        if total == 0:
            return empty, empty
        rank = np.arange(m)
        starts = counts.cumsum() - counts
        a = order[rank.repeat(counts)]
        b = order[np.arange(1, total + 1) + (rank - starts).repeat(counts)]
        i, j = np.minimum(a, b), np.maximum(a, b)
        if m > n:
            keep = i < n  # objects never test each other
            i, j = i[keep], j[keep]
        order = (i * m + j).argsort()
        i, j = i[order], j[order]
        radius = (diagonal[i] + diagonal[j]) / 2
    dx, dy = x[j] - x[i], y[j] - y[i]
    # highway-env's spherical pre-check, same operations: a pair it keeps may get an impact
    close = np.flatnonzero(~(np.sqrt(dx * dx + dy * dy) > radius + speed[i] * dt))
    if close.size == 0:
        return empty, empty
    # exact early-out on the first rectangle's two axes, for the few pairs left
    first, second = i[close].tolist(), j[close].tolist()
    if lists is None:
        lists = np.cos(heading).tolist(), np.sin(heading).tolist(), speed.tolist(), size[1].tolist(), size[2].tolist()
    cos, sin, v, half_length, half_width = lists
    kept_first, kept_second = [], []
    for a, b, ex, ey in zip(first, second, dx[close].tolist(), dy[close].tolist(), strict=True):
        ca, sa, cb, sb = cos[a], sin[a], cos[b], sin[b]
        sin_d, cos_d = abs(sb * ca - cb * sa), abs(cb * ca + sb * sa)  # relative heading
        lb, wb = half_length[b], half_width[b]
        rx, ry = (v[a] * ca - v[b] * cb) * dt, (v[a] * sa - v[b] * sb) * dt  # relative displacement
        if abs(ex * ca + ey * sa) - abs(rx * ca + ry * sa) - half_length[a] - (lb * cos_d + wb * sin_d) > MARGIN:
            continue
        if abs(ey * ca - ex * sa) - abs(ry * ca - rx * sa) - half_width[a] - (lb * sin_d + wb * cos_d) > MARGIN:
            continue
        kept_first.append(a)
        kept_second.append(b)
    return np.array(kept_first, dtype=np.intp), np.array(kept_second, dtype=np.intp)

def polygons_intersecting(
    everyone: list[Any],
    first: np.ndarray,
    second: np.ndarray,
    dt: float,
    motion: tuple[list[float], list[float], list[float]] | None = None,
) -> list[tuple[bool, bool, np.ndarray | None]]:
    """``vehicle._is_colliding(other, dt)``'s polygon test for the pairs (first, second) of ``everyone``.

    highway_env.utils.are_polygons_intersecting on each object's own ``polygon()`` (its corners
    come from a 2x2 matrix product, whose rounding depends on the BLAS, so they are not
    recomputed here) displaced by ``velocity * dt``, with the same float operations in the same
    order, on Python floats (the pairs are few; numpy's per-call cost would dominate): for each
    pair, whether the rectangles intersect, whether they will within ``dt``, and the translation
    that separates them (None unless they will). ``motion``: ``np.cos(heading)``, ``np.sin(heading)``
    and the speed of each of ``everyone``, if the caller has them (``velocity * dt`` from them).
    """
    corners: dict[int, tuple[list[float], list[float]]] = {}
    displacement: dict[int, tuple[float, float]] = {}
    for k in set(first.tolist()) | set(second.tolist()):
        o = everyone[k]
        if motion is None or type(o).polygon is not RoadObject.polygon:
            polygon = o.polygon()[:4]
            corners[k] = (polygon[:, 0].tolist(), polygon[:, 1].tolist())
        else:
            corners[k] = _corners(o, motion[0][k], motion[1][k])
        if motion is None:
            dx, dy = (o.velocity * dt).tolist()
        else:  # speed * direction, then * dt, as velocity * dt
            cos, sin, speed = motion
            dx, dy = speed[k] * cos[k] * dt, speed[k] * sin[k] * dt
        displacement[k] = (dx, dy)
    return [
        _separating_axes(corners[i], corners[j], displacement[i], displacement[j])
        for i, j in zip(first.tolist(), second.tolist(), strict=True)
    ]


_OUTLINES: dict[tuple[float, float], np.ndarray] = {}
"""RoadObject.polygon's corner array (2, 4) before rotation, per (LENGTH, WIDTH)."""


def _corners(o: Any, c: float, s: float) -> tuple[list[float], list[float]]:
    """The 4 corners of ``RoadObject.polygon()``, from ``c, s = np.cos(o.heading), np.sin(o.heading)``.

    The same rotation matrix product, on the same arrays (a fresh ``.T`` view of a (4, 2) array),
    so the same rounding; the translation by the position on Python floats.
    """
    key = (o.LENGTH, o.WIDTH)
    outline = _OUTLINES.get(key)
    if outline is None:
        length, width = key
        outline = _OUTLINES[key] = np.array(
            [
                [-length / 2, -width / 2],
                [-length / 2, +width / 2],
                [+length / 2, +width / 2],
                [+length / 2, -width / 2],
            ]
        ).T
    rotated_x, rotated_y = (np.array([[c, -s], [s, c]]) @ outline).tolist()
    x, y = o.position.tolist()
    return [a + x for a in rotated_x], [b + y for b in rotated_y]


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
