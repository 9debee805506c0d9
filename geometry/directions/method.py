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
   the others gets a seed of its own; see :func:`maximin_seeds`); the normalised cluster centres are the forbidden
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
near-side depth and ``CONTEXT_VOXELS`` voxels past the main object's box (a table) is voxelised only within that margin, on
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
(paper, Sec. 4)."""

from __future__ import annotations

import json
from dataclasses import dataclass
from typing import Mapping, Sequence

import numpy as np

from geometry.arrays import unit_vector
from geometry.directions.clusters import DEFAULT_K, single_thread
from geometry.directions.near_side import NEAR_BINS
from geometry.directions.neighbours import (CONTEXT_VOXELS, NeighbourDirections, Searched, all_axes, box_gap,
                                            bounded_nearest, clustered, contact_vectors, near_voxels)
from geometry.directions.sphere import (DEFAULT_RIM, DEFAULT_SAMPLES, SIDE_TOLERANCE, best_approach,
                                        best_side_approach, forbidden_mask, sphere_sampling)
from geometry.directions.voxels import DEFAULT_VOXEL, Voxels, bounds, check_grid, check_voxel, checked_voxelise
from reasoner.errors import CloudError


#: Space the hand needs around the main object, metres: neighbours closer than this are considered.
DEFAULT_RADIUS = 0.05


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
        return all_axes(self.neighbours)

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

    def side_approach(self, up: Sequence[float], tolerance: float = SIDE_TOLERANCE,
                      preferred: Sequence[float] | None = None) -> np.ndarray | None:
        """The side approach (unit, cloud frame) for pushing and drawing, with ``up`` (3,, any length) against
        gravity and the hand preferring the horizontal part of ``preferred`` (3,, any length; None: no preference):
        see :func:`geometry.directions.sphere.best_side_approach`."""
        towards = np.array([n.towards for n in self.neighbours]).reshape(-1, 3)
        return best_side_approach(self.sphere, self.forbidden, self.axes, towards, unit_vector(up, "up"), self.rim,
                                  tolerance, None if preferred is None else unit_vector(preferred, "preferred"))

    def to_dict(self) -> dict:
        """The answer as the JSON object ``afford directions --json`` prints."""
        return {
            "main": self.main,
            "neighbours": [{"object": n.object, "forbidden_axes": _rounded(n.axes)} for n in self.neighbours],
            "free_fraction": round(self.free_fraction, 6),
            "approach": None if self.approach is None else _rounded(self.approach),
        }

    def dumps(self) -> str:
        """The JSON text of :meth:`to_dict`."""
        return json.dumps(self.to_dict())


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
    reach = radius + depth + CONTEXT_VOXELS * voxel
    region = (mine.low - reach, mine.high + reach)  # a neighbour's voxels that can matter lie in here
    with single_thread():
        # Stage by stage over the neighbours rather than one neighbour at a time: the same computations in another
        # order, but each stage's code and data stay in the processor's caches (about 5 % faster).
        candidates = [(name, *near_voxels(points, their_low, their_high, voxel, region))
                      for name, (points, their_low, their_high) in boxes.items()
                      # Voxel means lie inside their points' bounding box (up to rounding, hence the nanometre), so
                      # boxes farther apart than the radius cannot hold voxels within it: neither voxelised nor
                      # searched.
                      if name != main and box_gap(mine.low, mine.high, their_low, their_high) <= radius + 1e-9]
        searched = []
        for name, theirs, whole in candidates:
            if theirs is None:
                continue
            distances, nearest = bounded_nearest(theirs, mine.points, radius, depth, voxel)
            closest = float(distances.min())
            if closest <= radius:
                back, _ = bounded_nearest(mine, theirs.points, closest + voxel, depth, voxel)  # a voxel to spare for rounding
                searched.append(Searched(name, theirs, whole, distances, nearest, back))
        contacts = [contact_vectors(mine, neighbour, voxel) for neighbour in searched]
        neighbours = [clustered(neighbour, contact, k, seed) for neighbour, contact in zip(searched, contacts)]
        sphere = sphere_sampling(samples)
        axes = all_axes(neighbours)
        forbidden = forbidden_mask(sphere, axes, rim)
        approach = best_approach(sphere, forbidden, axes, preferred, rim)
    note = "" if neighbours else f"no object within {radius:g} m of {main}: every direction is free"
    for array in (forbidden, preferred) + (() if approach is None else (approach,)):
        array.setflags(write=False)
    return Directions(main, mine, tuple(neighbours), sphere, forbidden, approach, preferred, radius, rim, note)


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
