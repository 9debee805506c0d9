"""One neighbour's forbidden axes (steps 2 to 5 of the direction method, geometry.directions.method): the bounded
nearest-voxel searches, the near side's normals (or, where one camera saw neither face, the directions towards the
neighbour), and their clusters. Metres and unit vectors in the clouds' frame."""

from __future__ import annotations

from dataclasses import dataclass, field
from functools import cached_property, lru_cache, partial
from typing import Callable, Sequence

import numpy as np

from geometry.arrays import in_box, kd_tree, unit_vector
from geometry.directions.clusters import DEFAULT_K, cluster_axes
from geometry.directions.near_side import NearSide, measured, near_cut, near_side
from geometry.directions.normals import normals_at, patch_normals
from geometry.directions.voxels import DEFAULT_VOXEL, Voxels, checked_voxelise, voxelise_near
from reasoner.errors import CloudError


#: Cosine of the largest angle between a main normal and a reversed neighbour normal for the surfaces to face.
FACING = float(np.cos(np.radians(60.0)))


#: Share of the near side that must face the neighbour for the normals alone to be used.
FACING_SHARE = 0.5


#: Selected voxels in a near-side normal's plane fit.
PATCH_NEIGHBOURS = 40


#: A plane fit whose second eigenvalue is below this share of the largest is a strip, not a patch.
STRIP_RATIO = 0.25


#: Neighbour voxels averaged for the direction towards the neighbour (one-camera case).
TOWARDS_VOXELS = 8


#: Voxels of margin, past the radius and the near-side depth, within which a large neighbour's voxels are kept: more
#: than the plane fits and TOWARDS_VOXELS reach from the voxels within the radius.
CONTEXT_VOXELS = 8


@dataclass(frozen=True, eq=False)
class NeighbourDirections:
    """One neighbour's share of the answer: its forbidden ``axes`` (m, 3; unit vectors from the main object towards
    it, cloud frame), the voxels per cluster ``sizes`` (m,), the closest voxel ``distance`` (metres), the main object's
    ``near`` side and the neighbour's ``voxels``.

    ``local`` holds the neighbour's voxels that the answer used; for a neighbour much larger than the main object
    (a table) those are only the ones near it, and ``whole`` voxelises all of it when ``voxels`` is first read.
    """

    object: str
    axes: np.ndarray
    sizes: np.ndarray
    distance: float
    near: NearSide
    local: Voxels = field(repr=False)
    whole: Callable[[], Voxels] | None = field(default=None, repr=False)

    @cached_property
    def voxels(self) -> Voxels:
        """All of the neighbour's voxels (cloud frame, metres)."""
        return self.local if self.whole is None else self.whole()

    @property
    def towards(self) -> np.ndarray:
        """The direction (3,, unit, cloud frame) in which the neighbour lies: the mean of its axes weighted by their
        clusters' voxels (the main's near side's mean normal); zero when the axes cancel (a neighbour all around)."""
        resultant = self.sizes @ self.axes
        norm = float(np.linalg.norm(resultant))
        return resultant / norm if norm > 1e-9 else np.zeros(3)


@dataclass(frozen=True, eq=False)
class Searched:
    """A neighbour within the radius with its searches done: its ``voxels`` (``whole`` as in
    :class:`NeighbourDirections`), and ``distances``, ``nearest`` and ``back`` as :func:`neighbour_directions`
    takes them."""

    name: str
    voxels: Voxels
    whole: Callable[[], Voxels] | None
    distances: np.ndarray
    nearest: np.ndarray
    back: np.ndarray


def neighbour_directions(name: str, main: Voxels, other: Voxels, *, k: int = DEFAULT_K, seed: int = 0,
                         voxel: float = DEFAULT_VOXEL, distances: np.ndarray | None = None,
                         nearest: np.ndarray | None = None, back: np.ndarray | None = None,
                         whole: Callable[[], Voxels] | None = None) -> NeighbourDirections:
    """The forbidden axes that the neighbour ``other`` imposes on ``main`` (steps 2 to 5 of the module docstring).

    ``distances``/``nearest`` (per main voxel: metres to, and index of, the nearest voxel of ``other``) are computed
    with a k-d tree unless given, and may be ``inf``/``len(other)`` beyond the first bins (see :func:`near_side`); so
    may ``back`` (per voxel of ``other``: metres to the nearest main voxel), from which the near side of ``other``
    is selected. ``other`` may hold only the neighbour's voxels near
    ``main`` (every one within the radius and a margin, see :data:`CONTEXT_VOXELS`); ``whole`` then gives all of them.
    """
    if distances is None or nearest is None:
        distances, nearest = other.tree.query(main.points)
    if back is None:
        back, _ = main.tree.query(other.points)
    searched = Searched(name, other, whole, distances, nearest, back)
    return clustered(searched, contact_vectors(main, searched, voxel), k, seed)


def contact_vectors(main: Voxels, searched: Searched, voxel: float) -> tuple[np.ndarray, NearSide]:
    """Steps 2 to 4 of the module docstring for one neighbour of ``main``, its searches done: the unit vectors (n, 3)
    that k-means clusters into its axes, and the main object's near side."""
    name, other, whole = searched.name, searched.voxels, searched.whole
    distances, nearest, back = searched.distances, searched.nearest, searched.back
    their_near = np.flatnonzero(back < near_cut(back, voxel))  # near_side's selection; back may hold inf
    near = near_side(distances, voxel, measure=partial(measured, whole or other, main.points))
    index = near.selected
    normals = near_normals(main, index)
    q = nearest[index]
    touched, where = np.unique(q, return_inverse=True)
    their_normals = near_normals(other, touched, patch=their_near)[where]
    facing = np.einsum("ij,ij->i", normals, -their_normals) >= FACING
    if facing.mean() >= FACING_SHARE:
        axes = normals[facing]
    else:
        measurable = distances[index] >= voxel / 2
        towards = directions_towards(main.points[index], other)
        axes = np.where(facing[:, None], normals, towards)[facing | measurable]
    if len(axes) == 0:  # nothing reliable: fall back on the closest pair of voxels (or the centroids, if they coincide)
        closest = int(np.argmin(distances))
        axis = other.points[nearest[closest]] - main.points[closest]
        if np.linalg.norm(axis) < 1e-12:
            axis = other.centroid - main.centroid
        if not np.linalg.norm(axis) >= 1e-12:
            raise CloudError(f"{name} lies where the main object lies (the same voxels and centroid): no direction "
                             "points towards it")
        axes = unit_vector(axis, f"{name}: direction")[None]
    return axes, near


def clustered(searched: Searched, contact: tuple[np.ndarray, NearSide], k: int, seed: int) -> NeighbourDirections:
    """Step 5 of the module docstring: the forbidden axes of the neighbour ``searched`` from its ``contact``."""
    vectors, near = contact
    centres, sizes = cluster_axes(vectors, k, seed)
    for array in (centres, sizes):
        array.setflags(write=False)
    return NeighbourDirections(searched.name, centres, sizes, float(searched.distances.min()), near,
                               searched.voxels, searched.whole)


def near_voxels(points: np.ndarray, low: np.ndarray, high: np.ndarray, voxel: float,
                 region: tuple[np.ndarray, np.ndarray]) -> tuple[Voxels | None, Callable[[], Voxels] | None]:
    """A neighbour's voxels (its checked ``points`` and their box's corners ``low`` and ``high``, metres) and
    ``None``; or, for one that reaches beyond the ``region`` (a table), only its voxels in the region (``None`` if
    it has none there) and a function voxelising all of it once, if asked."""
    if (low >= region[0]).all() and (high <= region[1]).all():
        return checked_voxelise(points, low, voxel), None
    return (voxelise_near(points, low, voxel, *region),
            lru_cache(maxsize=None)(partial(checked_voxelise, points, low, voxel)))


def all_axes(neighbours: Sequence[NeighbourDirections]) -> np.ndarray:
    """The forbidden axes (m, 3) of all ``neighbours``, in order."""
    return np.concatenate([n.axes for n in neighbours]) if neighbours else np.zeros((0, 3))


def near_normals(voxels: Voxels, index: np.ndarray, patch: np.ndarray | None = None) -> np.ndarray:
    """Unit normals at the voxels ``index``, pointing away from the object's centroid, fitted to the near-side voxels
    ``patch`` (default: ``index`` itself) where those form a patch around them, else to the whole object."""
    patch = index if patch is None else patch
    if len(patch) < 5:
        return voxels.normals(index)
    points = voxels.points[patch]
    normals, values = patch_normals(points, PATCH_NEIGHBOURS)  # one fit at every voxel of the patch
    if patch is not index:
        row = np.full(len(voxels), -1)
        row[patch] = np.arange(len(patch))
        row = row[index]
        normals, values = normals[row], values[row]
        outside = np.flatnonzero(row < 0)  # voxels off the patch: fitted to their nearest patch voxels
        if len(outside):
            normals[outside], values[outside] = normals_at(points, voxels.points[index[outside]], kd_tree(points),
                                                          PATCH_NEIGHBOURS)
    voxels.outward(normals, index)
    strip = np.flatnonzero(values[:, 1] < STRIP_RATIO * values[:, 2])
    if len(strip):
        normals[strip] = voxels.normals(index[strip])
    return normals


def directions_towards(points: np.ndarray, other: Voxels) -> np.ndarray:
    """Unit mean direction (m, 3) from each of ``points`` to its nearest voxels of ``other``."""
    count = min(TOWARDS_VOXELS, len(other))
    _, index = other.tree.query(points, k=count)
    offsets = (other.points[index.reshape(len(points), count)] - points[:, None, :]).mean(axis=1)
    return offsets / np.maximum(np.linalg.norm(offsets, axis=1, keepdims=True), 1e-12)


def box_gap(low: np.ndarray, high: np.ndarray, their_low: np.ndarray, their_high: np.ndarray) -> float:
    """The distance (metres) between two axis-aligned boxes given by their corners (0 if they overlap)."""
    return float(np.linalg.norm(np.maximum(0.0, np.maximum(low - their_high, their_low - high))))


def bounded_nearest(voxels: Voxels, points: np.ndarray, radius: float, depth: float,
             voxel: float) -> tuple[np.ndarray, np.ndarray]:
    """For each of ``points`` (n, 3, metres), the distance (metres) to the nearest of ``voxels`` and its index, as
    ``voxels.tree.query`` gives them, but only where the distance is below the smallest one plus ``depth`` metres
    (``inf`` and ``len(voxels)`` elsewhere), and only if the smallest one is within ``radius`` (else maybe none).

    Far queries are the slow ones in a k-d tree, and the near sides need none of them: the search is bounded, first
    by the depth past a contact (one voxel), then, if the closest distance is larger, by that distance plus the depth.
    """
    distances = np.full(len(points), np.inf)
    index = np.full(len(points), len(voxels))
    reach = radius + depth
    first = min(reach, voxel + depth)
    # A point outside the voxels' box grown by a bound is farther than that bound from every voxel: not queried.
    near = np.flatnonzero(in_box(points, voxels.low - first, voxels.high + first))
    found, which = voxels.tree.query(points[near], distance_upper_bound=first)
    distances[near], index[near] = found, which
    hit = np.isfinite(found)
    if hit.any():
        closest = float(found[hit].min())
        need = closest + depth if closest <= radius else first  # beyond the radius: no neighbour, no further search
    else:
        need = reach
    if need > first:
        missed = np.flatnonzero(in_box(points, voxels.low - need, voxels.high + need) & np.isinf(distances))
        distances[missed], index[missed] = voxels.tree.query(points[missed], distance_upper_bound=need)
    return distances, index
