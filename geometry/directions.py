"""Free and forbidden approach directions of a main object among its neighbours, from point clouds (paper Sec. 2.3, Fig. 6).

Frames and units: every point is in metres in the frame of the clouds it came from (one frame for all objects), and
every direction is a unit vector in that frame pointing away from the main object. A *forbidden axis* points from the
main object towards a neighbour; moving the main object (or bringing the hand in) along any direction within 90
degrees of it would run into that neighbour. The *approach* points from the main object towards the free side the
hand comes from.

The method, per neighbour within ``radius`` of the main object (closest voxel distance):

1. Voxelise both clouds (``voxel`` metres) so that point density does not weigh the result.
2. **Near side (our reading of the histogram step).** The paper bins "the distances from all voxels of the green block
   to all voxels from the blue block" and keeps the green voxels "below the first maximum". Taken literally, with
   every voxel pair in one histogram, the first maximum lies near the distance between the two centres, and almost
   every main voxel has some pair below it, so almost everything is selected -- not what Fig. 6c shows. We read the
   step per voxel instead: each main voxel contributes one distance, to its *nearest* neighbour voxel (a k-d tree
   query, not all pairs). In that histogram (bins one voxel wide, starting at the closest distance) the first bins
   hold the side facing the neighbour: a flat contact gives a sharp first peak (the touching face, Fig. 6b/6c), a
   curved one a slope. The selection is every voxel up to the end of the first maximum, found by walking from the
   first bin while the counts still rise, and stopping after at most three bins (three voxels of depth) so that a
   long slope -- a sphere, or a side only partly seen -- keeps to its near cap instead of climbing to its equator.
3. **Normals, pointing away from the main object** (each object's normals point away from its centroid). They are
   fitted to the selected voxels only (their ``PATCH_NEIGHBOURS`` nearest selected voxels), so a contact face's
   normals are not bent by the faces meeting it at its edges (the paper notes poor normals at borders and corners,
   Fig. 9a); where the selection is a thin strip that cannot carry a plane, the normal is fitted to the whole object.
4. **One-camera clouds.** A single camera usually sees neither face of a contact (a sphere resting on a box shows its
   upper half and the box's top around it). A selected voxel *faces* the neighbour when its normal and the
   neighbour's normal at the nearest voxel point at each other (within 60 degrees). If at least half the selection
   faces the neighbour, the paper's case, the facing normals are the axes. Otherwise the near side was not seen, and
   each voxel that is at least half a voxel from the neighbour contributes, instead of its normal, the mean
   direction from it to its 8 nearest neighbour voxels (facing voxels still give their normal).
5. k-means (scikit-learn, ``k`` clusters, default 8) on those unit vectors, started from maximin seeds (a seeded
   random vector, then each time the vector farthest from those chosen, so that a small group of directions far from
   the others gets a seed of its own; see :func:`_maximin_seeds`); the normalised cluster centres are the forbidden
   axes of the neighbour. A neighbour with fewer distinct vectors than ``k`` (closer than ``SAME_DIRECTION`` counts
   as the same) gets that many clusters;
   a cluster of fewer than three voxels is an outlier (typically one stray voxel at an edge) and is dropped, unless
   every cluster is that small (then the largest stays).
6. The half-sphere around each axis, and their union over all neighbours, is the forbidden set; its complement is
   the free set, evaluated on a Fibonacci sampling of the sphere (``samples`` directions, evenly spread, so the free
   share of the samples is the free share of the sphere's area). A direction within ``rim`` degrees of a half-sphere's
   rim (the contact plane) counts as free: sliding along a contact does not push into it, and this absorbs the few
   degrees by which noisy normals and oversegmenting k-means tilt the axes.

**Only what decides the answer is computed.** An object whose points' bounding box is farther than the radius from
the main object's voxels is checked but neither voxelised nor searched; one that reaches more than the radius, the
near-side depth and ``CONTEXT`` voxels past the main object's box (a table) is voxelised only within that margin, on
its whole cloud's grid, so that its voxels there are the same, and in full only when ``voxels`` is read (a plot).
The nearest-voxel searches are bounded: a
distance at least ``NEAR_BINS + 1`` bins past the closest one never decides a near side, so those voxels get ``inf``
and the first bins are counted alone; a near side's full histogram is measured only when it is read
(:class:`NearSide`). The answer is the one full searches and full voxelisations give
(``tests/geometry/test_directions_searches.py``).

**Best approach (the choice rule).** The hand's ``preferred`` direction (default straight up, +z of the cloud frame) if
it is free; otherwise the free sample direction nearest to it (largest dot product; the lowest sample index wins a
tie); ``None`` when no direction is free. With no neighbour within the radius every direction is free, the approach is
the preferred direction, and :attr:`Directions.note` says so.

Limitations that remain: a contact that the camera cannot see at all (a camera straight above a sphere on a box sees
none of the sphere's lower half, so the gap looks 4 cm wide) is not found; with one camera the axes are tilted
towards the camera, so directions towards the camera may come out forbidden; when both faces of a side-by-side
contact are hidden, the direction is estimated from the visible rims at voxel scale and can tilt by tens of degrees;
and every axis forbids a full half-sphere, so a neighbour taller than the main object and close to it can forbid
"up" even though lifting would clear it. Objects that hook around each other are beyond straight-line directions
(paper, Sec. 4).
"""

from __future__ import annotations

import json
from contextlib import ExitStack, contextmanager
from dataclasses import dataclass, field
from functools import cached_property, lru_cache, partial
from typing import Callable, Mapping, Sequence

import numpy as np

from geometry.transforms import unit_vector
from geometry.voxels import (DEFAULT_VOXEL, Voxels, bounds, check_grid, check_voxel, checked_voxelise, in_box,
                             kd_tree, local_planes, plane_fit, voxelise_near)
from reasoner.errors import CloudError

#: Space the hand needs around the main object, metres: neighbours closer than this are considered.
DEFAULT_RADIUS = 0.05
#: Clusters per neighbour (paper: "k of about 8 leads to good results").
DEFAULT_K = 8
#: Directions in the sphere sampling (about 2 degrees apart).
DEFAULT_SAMPLES = 10_000
#: Degrees next to a half-sphere's rim that count as free.
DEFAULT_RIM = 10.0
#: Most histogram bins (voxel depths) a near side may span.
NEAR_BINS = 3
#: Cosine of the largest angle between a main normal and a reversed neighbour normal for the surfaces to face.
FACING = float(np.cos(np.radians(60.0)))
#: Share of the near side that must face the neighbour for the normals alone to be used.
SEEN = 0.5
#: Selected voxels in a near-side normal's plane fit.
PATCH_NEIGHBOURS = 40
#: A plane fit whose second eigenvalue is below this share of the largest is a strip, not a patch.
STRIP = 0.25
#: Clusters with fewer voxels are outliers (a stray edge voxel) and dropped, unless every cluster is that small.
MIN_CLUSTER = 3
#: Neighbour voxels averaged for the direction towards the neighbour (one-camera case).
TOWARDS = 8
#: Voxels of margin, past the radius and the near-side depth, within which a large neighbour's voxels are kept: more
#: than the plane fits and TOWARDS reach from the voxels within the radius.
CONTEXT = 8


@dataclass(frozen=True, eq=False)
class NearSide:
    """The main object's voxels facing one neighbour: ``selected`` (indices into the main voxels) and the ``cut``
    (metres) below which a voxel's distance to the nearest neighbour voxel selects it; the histogram of those
    distances has bins ``width`` metres wide (``counts`` per bin, ``edges`` in metres).

    ``measure`` returns every main voxel's distance (metres). The selection needs only the voxels in the first bins,
    so ``distances``, ``counts`` and ``edges`` are computed when first read (for a plot, say).
    """

    selected: np.ndarray
    cut: float
    width: float
    measure: Callable[[], np.ndarray] = field(repr=False)

    @cached_property
    def distances(self) -> np.ndarray:
        """Per main voxel, the distance (metres) to the nearest voxel of the neighbour."""
        return self.measure()

    @cached_property
    def _histogram(self) -> tuple[np.ndarray, np.ndarray]:
        return _histogram(self.distances, self.width)

    @property
    def counts(self) -> np.ndarray:
        """Voxels per histogram bin."""
        return self._histogram[0]

    @property
    def edges(self) -> np.ndarray:
        """The histogram's bin edges (metres), from the smallest distance on."""
        return self._histogram[1]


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


@dataclass(frozen=True, eq=False)
class Directions:
    """The free and forbidden directions of ``main``: unit vectors in the cloud frame pointing away from it.

    ``sphere`` (S, 3) is the direction sampling and ``forbidden`` (S,) marks the forbidden samples; ``approach`` (3,)
    is the chosen approach (``None`` if nothing is free); ``rim`` is in degrees; ``note`` is empty or says why the
    answer is trivial.
    """

    main: str
    voxels: Voxels
    neighbours: tuple[NeighbourDirections, ...]
    sphere: np.ndarray
    forbidden: np.ndarray
    approach: np.ndarray | None
    preferred: np.ndarray
    radius: float
    rim: float
    note: str

    @property
    def axes(self) -> np.ndarray:
        """All forbidden axes (m, 3), unit vectors, cloud frame."""
        return _all_axes(self.neighbours)

    @property
    def free_fraction(self) -> float:
        """The share of the sphere of directions that is free (0 to 1)."""
        return float(1 - self.forbidden.mean())

    @property
    def free(self) -> np.ndarray:
        """The free sample directions (F, 3), unit vectors, cloud frame."""
        return self.sphere[~self.forbidden]

    def is_forbidden(self, direction: Sequence[float]) -> bool:
        """Whether ``direction`` (3,, any length, cloud frame) lies in the forbidden set (exactly, not on the sampling)."""
        return bool(forbidden_mask(np.atleast_2d(unit_vector(direction, "direction")), self.axes, self.rim)[0])

    def to_json(self) -> dict:
        """The answer as the JSON object ``afford directions --json`` prints."""
        return {
            "main": self.main,
            "neighbours": [{"object": n.object, "forbidden_axes": _rounded(n.axes)} for n in self.neighbours],
            "free_fraction": round(self.free_fraction, 6),
            "approach": None if self.approach is None else _rounded(self.approach),
        }

    def dumps(self) -> str:
        """The JSON text of :meth:`to_json`."""
        return json.dumps(self.to_json())


def fibonacci_sphere(count: int) -> np.ndarray:
    """``count`` unit vectors (count, 3) spread evenly over the sphere (Fibonacci lattice), deterministic."""
    index = np.arange(count) + 0.5
    z = 1 - 2 * index / count
    ring = np.sqrt(1 - z * z)
    angle = np.pi * (1 + 5**0.5) * index
    return np.column_stack([ring * np.cos(angle), ring * np.sin(angle), z])


def forbidden_mask(directions: np.ndarray, axes: np.ndarray, rim: float) -> np.ndarray:
    """For unit ``directions`` (S, 3): whether each lies in the half-sphere around one of the unit ``axes`` (m, 3),
    less a band of ``rim`` degrees at the rim."""
    if len(axes) == 0:
        return np.zeros(len(directions), dtype=bool)
    return (axes @ directions.T).max(axis=0) > np.sin(np.radians(rim))  # (m, S): twice as fast as any() over (S, m)


def near_side(distances: np.ndarray, width: float, measure: Callable[[], np.ndarray] | None = None) -> NearSide:
    """Select the voxels below the first maximum of the histogram of ``distances`` (metres, one per voxel, to the
    nearest neighbour voxel), bins ``width`` metres wide from the smallest distance; see the module docstring.

    ``distances`` may be ``inf`` for voxels at least ``NEAR_BINS + 1`` bins beyond the smallest distance, which never
    decide the selection; ``measure`` then returns them all, for the histogram.
    """
    if measure is None:
        if not np.isfinite(distances).all():
            raise ValueError("near_side: distances with inf need a measure for the complete histogram")
        measure = partial(_given, distances)
    cut = _near_cut(distances, width)
    return NearSide(np.flatnonzero(distances < cut), cut, width, measure)


def _near_cut(distances: np.ndarray, width: float) -> float:
    """The end (metres) of the first maximum of the histogram of ``distances`` (``inf`` allowed as in near_side)."""
    finite = np.isfinite(distances)
    if finite.all():
        counts, edges = _histogram(distances, width)
    else:
        # Some distance lies NEAR_BINS + 1 bins or more past the smallest, so the full histogram has more than
        # NEAR_BINS bins and its first NEAR_BINS are half-open, [edge, next edge): counted here from the same edges.
        low = float(distances[finite].min())
        edges = low + np.arange(NEAR_BINS + 1) * width
        counts = np.diff(np.searchsorted(np.sort(distances[finite]), edges))
    return float(edges[_first_peak(counts) + 1])


def _given(distances: np.ndarray) -> np.ndarray:
    return distances


def _measured(voxels: Voxels | Callable[[], Voxels], points: np.ndarray) -> np.ndarray:
    """The distance (metres) from each of ``points`` to the nearest of ``voxels`` (or of what it returns), unbounded."""
    return (voxels if isinstance(voxels, Voxels) else voxels()).tree.query(points)[0]


def _histogram(distances: np.ndarray, width: float) -> tuple[np.ndarray, np.ndarray]:
    """Counts and edges (metres) of the histogram of ``distances`` in bins ``width`` wide from the smallest one."""
    low = float(distances.min())
    edges = low + np.arange(int((distances.max() - low) // width) + 2) * width
    counts, _ = np.histogram(distances, bins=edges)
    return counts, edges


def _first_peak(counts: np.ndarray) -> int:
    """The last bin of the first maximum of ``counts``: walk while the counts rise, at most ``NEAR_BINS`` bins."""
    peak = 0
    while peak + 1 < min(len(counts), NEAR_BINS) and counts[peak + 1] > counts[peak]:
        peak += 1
    return peak


def neighbour_directions(name: str, main: Voxels, other: Voxels, *, k: int = DEFAULT_K, seed: int = 0,
                         voxel: float = DEFAULT_VOXEL, distances: np.ndarray | None = None,
                         nearest: np.ndarray | None = None, back: np.ndarray | None = None,
                         whole: Callable[[], Voxels] | None = None) -> NeighbourDirections:
    """The forbidden axes that the neighbour ``other`` imposes on ``main`` (steps 2 to 5 of the module docstring).

    ``distances``/``nearest`` (per main voxel: metres to, and index of, the nearest voxel of ``other``) are computed
    with a k-d tree unless given, and may be ``inf``/``len(other)`` beyond the first bins (see :func:`near_side`); so
    may ``back`` (per voxel of ``other``: metres to the nearest main voxel), from which the near side of ``other``
    is selected. ``other`` may hold only the neighbour's voxels near
    ``main`` (every one within the radius and a margin, see :data:`CONTEXT`); ``whole`` then gives all of them.
    """
    if distances is None or nearest is None:
        distances, nearest = other.tree.query(main.points)
    if back is None:
        back, _ = main.tree.query(other.points)
    searched = _Searched(name, other, whole, distances, nearest, back)
    return _clustered(searched, _contact(main, searched, voxel), k, seed)


@dataclass(frozen=True, eq=False)
class _Searched:
    """A neighbour within the radius with its searches done: its ``voxels`` (``whole`` as in
    :class:`NeighbourDirections`), and ``distances``, ``nearest`` and ``back`` as :func:`neighbour_directions`
    takes them."""

    name: str
    voxels: Voxels
    whole: Callable[[], Voxels] | None
    distances: np.ndarray
    nearest: np.ndarray
    back: np.ndarray


def _contact(main: Voxels, searched: _Searched, voxel: float) -> tuple[np.ndarray, NearSide]:
    """Steps 2 to 4 of the module docstring for one neighbour of ``main``, its searches done: the unit vectors (n, 3)
    that k-means clusters into its axes, and the main object's near side."""
    name, other, whole = searched.name, searched.voxels, searched.whole
    distances, nearest, back = searched.distances, searched.nearest, searched.back
    their_near = np.flatnonzero(back < _near_cut(back, voxel))  # near_side's selection; back may hold inf
    near = near_side(distances, voxel, measure=partial(_measured, whole or other, main.points))
    index = near.selected
    normals = _near_normals(main, index)
    q = nearest[index]
    touched, where = np.unique(q, return_inverse=True)
    their_normals = _near_normals(other, touched, patch=their_near)[where]
    facing = np.einsum("ij,ij->i", normals, -their_normals) >= FACING
    if facing.mean() >= SEEN:
        axes = normals[facing]
    else:
        measurable = distances[index] >= voxel / 2
        towards = _towards(main.points[index], other)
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


def _clustered(searched: _Searched, contact: tuple[np.ndarray, NearSide], k: int, seed: int) -> NeighbourDirections:
    """Step 5 of the module docstring: the forbidden axes of the neighbour ``searched`` from its ``contact``."""
    vectors, near = contact
    centres, sizes = _cluster(vectors, k, seed)
    for array in (centres, sizes):
        array.setflags(write=False)
    return NeighbourDirections(searched.name, centres, sizes, float(searched.distances.min()), near,
                               searched.voxels, searched.whole)


def approach_directions(clouds: Mapping[str, np.ndarray], main: str, *, radius: float = DEFAULT_RADIUS,
                        voxel: float = DEFAULT_VOXEL, k: int = DEFAULT_K, seed: int = 0,
                        preferred: Sequence[float] = (0.0, 0.0, 1.0), samples: int = DEFAULT_SAMPLES,
                        rim: float = DEFAULT_RIM) -> Directions:
    """Free and forbidden directions of ``main`` among the other objects of ``clouds`` ({name: (N, 3) points, metres,
    one frame}) that come within ``radius`` metres of it, and the best approach for a hand preferring ``preferred``."""
    _check_parameters(radius, voxel, k, samples, rim)
    if main not in clouds:
        known = ", ".join(sorted(clouds)) or "none"
        raise CloudError(f"main object {main!r} is not in the clouds (objects: {known})")
    preferred = unit_vector(preferred, "preferred direction")
    boxes = {name: bounds(points, name) for name, points in clouds.items()}  # every cloud is checked, near or far
    for name, (_, low, high) in boxes.items():
        check_grid(low, high, voxel, name)
    points, low, _ = boxes[main]
    mine = checked_voxelise(points, low, voxel)
    if len(mine) < k:
        raise CloudError(f"{main}: {len(mine)} voxels of {voxel} m, fewer than k = {k} clusters")
    depth = (NEAR_BINS + 1) * voxel  # distances past the closest one plus this never decide a near side (see near_side)
    reach = radius + depth + CONTEXT * voxel
    region = (mine.low - reach, mine.high + reach)  # a neighbour's voxels that can matter lie in here
    with _single_thread():
        # Stage by stage over the neighbours rather than one neighbour at a time: the same computations in another
        # order, but each stage's code and data stay in the processor's caches (about 5 % faster).
        candidates = [(name, *_near_voxels(points, their_low, their_high, voxel, region))
                      for name, (points, their_low, their_high) in boxes.items()
                      # Voxel means lie inside their points' bounding box (up to rounding, hence the nanometre), so
                      # boxes farther apart than the radius cannot hold voxels within it: neither voxelised nor
                      # searched.
                      if name != main and _box_gap(mine.low, mine.high, their_low, their_high) <= radius + 1e-9]
        searched = []
        for name, theirs, whole in candidates:
            if theirs is None:
                continue
            distances, nearest = _nearest(theirs, mine.points, radius, depth, voxel)
            closest = float(distances.min())
            if closest <= radius:
                back, _ = _nearest(mine, theirs.points, closest + voxel, depth, voxel)  # a voxel to spare for rounding
                searched.append(_Searched(name, theirs, whole, distances, nearest, back))
        contacts = [_contact(mine, neighbour, voxel) for neighbour in searched]
        neighbours = [_clustered(neighbour, contact, k, seed) for neighbour, contact in zip(searched, contacts)]
        sphere = _sphere(samples)
        axes = _all_axes(neighbours)
        forbidden = forbidden_mask(sphere, axes, rim)
        approach = best_approach(sphere, forbidden, axes, preferred, rim)
    note = "" if neighbours else f"no object within {radius:g} m of {main}: every direction is free"
    for array in (forbidden, preferred) + (() if approach is None else (approach,)):
        array.setflags(write=False)
    return Directions(main, mine, tuple(neighbours), sphere, forbidden, approach, preferred, radius, rim, note)


def _near_voxels(points: np.ndarray, low: np.ndarray, high: np.ndarray, voxel: float,
                 region: tuple[np.ndarray, np.ndarray]) -> tuple[Voxels | None, Callable[[], Voxels] | None]:
    """A neighbour's voxels (its checked ``points`` and their box's corners ``low`` and ``high``, metres) and
    ``None``; or, for one that reaches beyond the ``region`` (a table), only its voxels in the region (``None`` if
    it has none there) and a function voxelising all of it once, if asked."""
    if (low >= region[0]).all() and (high <= region[1]).all():
        return checked_voxelise(points, low, voxel), None
    return (voxelise_near(points, low, voxel, *region),
            lru_cache(maxsize=None)(partial(checked_voxelise, points, low, voxel)))


def _all_axes(neighbours: Sequence[NeighbourDirections]) -> np.ndarray:
    """The forbidden axes (m, 3) of all ``neighbours``, in order."""
    return np.concatenate([n.axes for n in neighbours]) if neighbours else np.zeros((0, 3))


def best_approach(sphere: np.ndarray, forbidden: np.ndarray, axes: np.ndarray, preferred: np.ndarray,
                  rim: float) -> np.ndarray | None:
    """The choice rule: ``preferred`` if free, else the free sample nearest to it, else ``None`` (unit vectors)."""
    if not forbidden_mask(preferred[None], axes, rim)[0]:
        return preferred.copy()
    if forbidden.all():
        return None
    score = np.where(forbidden, -np.inf, sphere @ preferred)
    return sphere[int(np.argmax(score))].copy()


#: Degrees from the horizontal plane within which a side approach may lie.
SIDE_TOLERANCE = 10.0


def best_side_approach(directions: Directions, up: np.ndarray, tolerance: float = SIDE_TOLERANCE) -> np.ndarray | None:
    """The side approach rule, for pushing and drawing: of the sample directions within ``tolerance`` degrees of the
    plane perpendicular to ``up`` (unit, cloud frame) whose opposite is free too (the hand comes from one side and
    moves the object towards the other), the one farthest from every forbidden half-sphere, both ways; ``None`` if
    no horizontal line through the object is free both ways."""
    sphere, axes = directions.sphere, directions.axes
    candidates = (np.abs(sphere @ up) <= np.sin(np.radians(tolerance))) & ~directions.forbidden
    if len(axes) == 0:
        margin = -np.abs(sphere @ up)  # nothing near: the most horizontal direction
    else:
        alignment = axes @ sphere.T  # (m, S), as in forbidden_mask
        candidates &= ~((-alignment).max(axis=0) > np.sin(np.radians(directions.rim)))  # the opposite is free too
        margin = -np.abs(alignment).max(axis=0)
    if not candidates.any():
        return None
    return sphere[int(np.argmax(np.where(candidates, margin, -np.inf)))].copy()


def _near_normals(voxels: Voxels, index: np.ndarray, patch: np.ndarray | None = None) -> np.ndarray:
    """Unit normals at the voxels ``index``, pointing away from the object's centroid, fitted to the near-side voxels
    ``patch`` (default: ``index`` itself) where those form a patch around them, else to the whole object."""
    patch = index if patch is None else patch
    if len(patch) < 5:
        return voxels.normals(index)
    points = voxels.points[patch]
    normals, values = local_planes(points, PATCH_NEIGHBOURS)  # one fit at every voxel of the patch
    if patch is not index:
        row = np.full(len(voxels), -1)
        row[patch] = np.arange(len(patch))
        row = row[index]
        normals, values = normals[row], values[row]
        outside = np.flatnonzero(row < 0)  # voxels off the patch: fitted to their nearest patch voxels
        if len(outside):
            normals[outside], values[outside] = plane_fit(points, voxels.points[index[outside]], kd_tree(points),
                                                          PATCH_NEIGHBOURS)
    voxels.outward(normals, index)
    strip = np.flatnonzero(values[:, 1] < STRIP * values[:, 2])
    if len(strip):
        normals[strip] = voxels.normals(index[strip])
    return normals


def _towards(points: np.ndarray, other: Voxels) -> np.ndarray:
    """Unit mean direction (m, 3) from each of ``points`` to its nearest voxels of ``other``."""
    count = min(TOWARDS, len(other))
    _, index = other.tree.query(points, k=count)
    offsets = (other.points[index.reshape(len(points), count)] - points[:, None, :]).mean(axis=1)
    return offsets / np.maximum(np.linalg.norm(offsets, axis=1, keepdims=True), 1e-12)


def _cluster(axes: np.ndarray, k: int, seed: int) -> tuple[np.ndarray, np.ndarray]:
    """Seeded k-means on unit vectors (n, 3): unit cluster centres (m, 3) and cluster sizes (m,), m <= k."""
    from sklearn import config_context
    from sklearn.cluster import KMeans

    seeds = _maximin_seeds(axes, k, seed)
    if len(seeds) == 1:
        return np.atleast_2d(unit_vector(axes.mean(axis=0), "cluster axis")), np.array([len(axes)])
    # The fit's own checks repeat ours (finite unit vectors, valid parameters) and cost about a tenth of it.
    with _single_thread(), config_context(assume_finite=True, skip_parameter_validation=True):
        fitted = KMeans(n_clusters=len(seeds), init=seeds, n_init=1).fit(axes)
    centres = fitted.cluster_centers_ / np.linalg.norm(fitted.cluster_centers_, axis=1, keepdims=True)
    sizes = np.bincount(fitted.labels_, minlength=len(seeds))
    kept = sizes >= MIN_CLUSTER if (sizes >= MIN_CLUSTER).any() else sizes == sizes.max()
    return centres[kept], sizes[kept]


#: Vectors closer than this (1 - cosine, about 1.4e-6 radians apart) are one direction to the k-means seeding.
SAME_DIRECTION = 1e-12


def _maximin_seeds(axes: np.ndarray, k: int, seed: int) -> np.ndarray:
    """Up to ``k`` of the unit vectors ``axes`` (n, 3) to start k-means from (maximin seeding): a seeded random one,
    then each time the one farthest from all chosen, until ``k`` are chosen or every vector lies within
    ``SAME_DIRECTION`` of a chosen one.

    Chosen over scikit-learn's k-means++, which adds about half to the time of a fit on a few hundred vectors (its
    per-call checks). Maximin seeds the most distinct directions first: a small group of normals far from the others
    (a small contact face) gets a seed of its own instead of depending on a random draw, and so does a stray normal,
    whose cluster is then too small to keep (MIN_CLUSTER). A noisy contact therefore ends with fewer than ``k`` axes
    and fewer stray ones than k-means++ left (a box alone on a table: 57 % of the sphere free instead of 46 %, the
    ideal about 59 %), while three or more stray normals far from the rest make an axis (more forbidden, not less).
    """
    chosen = [int(np.random.default_rng(seed).integers(len(axes)))]
    gap = 1 - axes @ axes[chosen[0]]  # half the squared distance between unit vectors
    while len(chosen) < k:
        farthest = int(np.argmax(gap))
        if gap[farthest] <= SAME_DIRECTION:
            break
        chosen.append(farthest)
        gap = np.minimum(gap, 1 - axes @ axes[farthest])
    return axes[chosen]


@lru_cache(maxsize=None)
def _threadpools():
    """One threadpoolctl controller per process: finding the thread pools scans every loaded library (~2 ms)."""
    import sklearn.cluster  # noqa: F401  (loads the OpenMP runtime that k-means uses, so that it is found)
    from threadpoolctl import ThreadpoolController

    return ThreadpoolController()


@contextmanager
def _single_thread():
    """A context in which BLAS, OpenMP and open3d run one thread. Matrices of a few thousand 3-vectors gain nothing
    from more threads, and on a loaded machine their waiting for each other costs a lot (the sphere's 10,000 x m
    product takes ten times longer with two BLAS threads when the other core is busy). Re-entering it inside itself
    is cheap: open3d's thread count, whose setting costs about 35 microseconds, is then left alone."""
    import open3d as o3d

    threads = o3d.utility.get_max_threads()
    with _threadpools().limit(limits=1), ExitStack() as restore:
        if threads != 1:
            o3d.utility.set_max_threads(1)
            restore.callback(o3d.utility.set_max_threads, threads)
        yield


@lru_cache(maxsize=8)
def _sphere(count: int) -> np.ndarray:
    """The read-only Fibonacci sampling of ``count`` directions, computed once per count."""
    sphere = fibonacci_sphere(count)
    sphere.setflags(write=False)
    return sphere


def _box_gap(low: np.ndarray, high: np.ndarray, their_low: np.ndarray, their_high: np.ndarray) -> float:
    """The distance (metres) between two axis-aligned boxes given by their corners (0 if they overlap)."""
    return float(np.linalg.norm(np.maximum(0.0, np.maximum(low - their_high, their_low - high))))


def _nearest(voxels: Voxels, points: np.ndarray, radius: float, depth: float,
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


def _check_parameters(radius: float, voxel: float, k: int, samples: int, rim: float) -> None:
    if not (np.isfinite(radius) and radius > 0):
        raise CloudError(f"the radius must be a positive number of metres, got {radius}")
    check_voxel(voxel)
    if isinstance(k, bool) or not isinstance(k, (int, np.integer)) or k < 1:
        raise CloudError(f"k must be a positive whole number of clusters, got {k}")
    if not isinstance(samples, (int, np.integer)) or samples < 1:
        raise CloudError(f"the sphere sampling needs a positive number of directions, got {samples}")
    if not (np.isfinite(rim) and 0 <= rim < 90):
        raise CloudError(f"the rim must be between 0 and 90 degrees, got {rim}")



def _rounded(array: np.ndarray) -> list:
    return np.round(np.asarray(array, dtype=float), 6).tolist()
