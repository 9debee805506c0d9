"""Which segmented objects touch, and which object each one rests on (its support), from one view's clouds.

All clouds, the table plane and ``up`` (the unit vector against gravity) are in one frame, metres.

- Two objects touch when their clouds come within ``touch_distance``. Its default,
  ``voxel_resolution + 3 * sensor_noise`` (0.0075 + 3 * 0.002 = 0.0135 m), allows for the segment boundaries being
  drawn at voxel granularity and for the depth noise of both surfaces.
- One view hides the faces in contact with the table (a sphere resting on it shows its lowest visible point about
  2 cm up from a camera looking down at 45 degrees), so contact with the table is tested against the plane instead:
  an object touches the table when its lowest point, measured from the plane along gravity, is at most
  ``table_distance`` (default 0.03 m) above it, and no other object lies below it (next item).
- The same view hides the faces an object rests on when it stands on another object (an orange on a board: its
  lowest visible points are 1.5 cm above the board, beyond the touching distance), so what lies below an object's
  lowest point is tested too. Its low band is its points within ``3 * sensor_noise`` of its lowest point; another
  object Y lies below it when at least half of the band, projected along gravity, falls in Y's footprint (convex
  hull of Y's projected points) at least ``touch_distance`` inside its edge (an object standing behind a board,
  its base hidden by the board, shows its lowest points just above the board's far edge), some of Y's points no
  higher than the lowest point plus ``touch_distance`` lie within ``touch_distance`` of the band across gravity
  (the highest of them is Y's top there), and those points are raised: their 10 % quantile lies more than
  ``raised`` (default 0.01 m, the table plane's inlier distance) above the table, so that they are a top X can
  stand on, not the side of an object beside X reaching down to the table. Of several such objects, the one whose
  top there is highest lies below. The object touches it when its lowest point is at most ``table_distance`` above
  that top, and it never touches the table through the plane test (it stands on that object, not on the table).
- The support of an object X is what lies below its lowest point (previous item) if X touches it; failing that,
  the table, if X touches it; failing that, the touching object Y directly below X: Y's centroid is lower along
  gravity and X's centroid, projected along gravity, falls inside the convex hull of Y's projected points (of
  several, the one whose top is highest); failing that (nothing floats), what lies below X's lowest point though
  farther than ``table_distance`` below it (a base hidden behind an object in front), or else the table, and X
  touches it; with no table, none. (The centroid rule alone took a spoon holder to stand on the spoon lying against
  its foot, whose footprint, with a few of the holder's points, held the holder's centroid.)
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Mapping

import numpy as np
from scipy.spatial import ConvexHull, QhullError

from geometry.perception.table_plane import DEFAULT_DISTANCE, Plane
from geometry.perception.supervoxels import SupervoxelParams
from geometry.arrays import box_corners, in_box, kd_tree, unit_vector
from reasoner.errors import CloudError

#: Standard deviation (m) of a Kinect-like depth sensor's noise at about 1 m.
DEFAULT_SENSOR_NOISE = 0.002
#: How far (m) above the table plane, along gravity, an object's lowest visible point may be for it to touch it.
DEFAULT_TABLE_DISTANCE = 0.03
#: A surface below an object is raised when this quantile of its points near the object's low band lies more than
#: ``raised`` (default: the table plane's inlier distance) above the table.
RAISED_QUANTILE = 0.1
DEFAULT_RAISED = DEFAULT_DISTANCE


def default_touch_distance(voxel_resolution: float = SupervoxelParams.voxel_resolution,
                           sensor_noise: float = DEFAULT_SENSOR_NOISE) -> float:
    """The default touching threshold (m): one voxel for the segment boundaries plus three noise deviations."""
    return voxel_resolution + 3.0 * sensor_noise


@dataclass(frozen=True)
class Contacts:
    """Touching pairs (sorted names, each pair sorted) and each object's support (object name -> support name)."""

    touching: tuple[tuple[str, str], ...]
    support: Mapping[str, str]


def contacts(clouds: Mapping[str, np.ndarray], up: np.ndarray, table: str | None = None, plane: Plane | None = None,
             touch_distance: float | None = None, table_distance: float = DEFAULT_TABLE_DISTANCE,
             sensor_noise: float = DEFAULT_SENSOR_NOISE, raised: float = DEFAULT_RAISED) -> Contacts:
    """Touching pairs and supports of the objects in ``clouds`` ({name: (N, 3) points}); ``table`` names the cloud
    of the table, whose contacts are tested against ``plane`` along ``up`` (unit vector against gravity);
    ``sensor_noise`` sets the low band and ``raised`` how far above the plane a surface below an object must be
    (see the module docstring)."""
    touch = default_touch_distance() if touch_distance is None else float(touch_distance)
    if not all(np.isfinite(value) and value >= 0 for value in (touch, table_distance, sensor_noise, raised)):
        raise CloudError("contacts: the touching distances, the sensor noise and the raised height must be "
                         "non-negative numbers of metres")
    up = unit_vector(up, "contacts: up")
    if table is not None and (plane is None or table not in clouds):
        raise CloudError("contacts: a table needs its plane and its cloud")
    objects = [name for name in clouds if name != table]
    for name in objects:
        if len(clouds[name]) == 0:
            raise CloudError(f"contacts: the cloud of {name} is empty")
    heights = {name: np.asarray(clouds[name], dtype=float) @ up for name in objects}
    touching: set[tuple[str, str]] = set()
    boxes = {name: box_corners(np.asarray(clouds[name], dtype=float)) for name in objects}
    for a, b in _near_pairs(objects, boxes, touch):
        if _clouds_touch(clouds[a], clouds[b], touch, boxes[a], boxes[b]):
            touching.add(tuple(sorted((a, b))))
    basis = _horizontal_basis(up)
    flat = {name: np.asarray(clouds[name], dtype=float) @ basis for name in objects}
    corners = [box_corners(flat[name]) for name in objects]
    footprints = (np.array([low for low, _ in corners]).reshape(-1, 2),
                  np.array([high for _, high in corners]).reshape(-1, 2),
                  np.array([heights[name].min() for name in objects]))
    elevation = None
    if plane is not None:
        elevation = {name: _along_gravity(clouds[name], plane, up) for name in objects}
    over_something: set[str] = set()
    below_of: dict[str, str] = {}
    resting_on: dict[str, str] = {}
    for name in objects:
        below = _below(name, objects, flat, heights, elevation, touch, 3.0 * sensor_noise, raised, footprints)
        if below is None:
            continue
        over_something.add(name)
        other, top = below
        below_of[name] = other
        if heights[name].min() - top <= table_distance:
            touching.add(tuple(sorted((name, other))))
        if tuple(sorted((name, other))) in touching:
            resting_on[name] = other
    on_table: set[str] = set()
    if table is not None:
        for name in objects:
            if name not in over_something and _touches_plane(clouds[name], plane, up, table_distance):
                on_table.add(name)
                touching.add(tuple(sorted((name, table))))
    support: dict[str, str] = dict(resting_on)
    for name in objects:
        if name in support:
            continue
        if name in on_table:
            support[name] = table
            continue
        centre = np.asarray(clouds[name], dtype=float).mean(axis=0)
        below = []
        for pair in touching:
            if name not in pair or table in pair:
                continue
            other = pair[0] if pair[1] == name else pair[1]
            if heights[other].mean() < heights[name].mean() and _over(centre, clouds[other], basis):
                below.append((heights[other].max(), other))
        if below:
            support[name] = max(below)[1]
    for name in objects:  # nothing floats: what found no support rests on what lies below it, else on the table
        if name not in support and (name in below_of or table is not None):
            support[name] = below_of.get(name, table)
            touching.add(tuple(sorted((name, support[name]))))
    return Contacts(tuple(sorted(touching)), support)


def _below(name: str, objects: list[str], flat: Mapping[str, np.ndarray], heights: Mapping[str, np.ndarray],
           elevation: Mapping[str, np.ndarray] | None, reach: float, band: float,
           raised: float, footprints: tuple) -> tuple[str, float] | None:
    """The object that lies below the low band of ``name`` and that object's top there, or None (see the module
    docstring); ``flat`` holds the points across gravity, ``heights`` along up, ``elevation`` (None: no table) the
    heights above the table plane along gravity; ``footprints``: per object of ``objects``, the low and high corners
    of its points across gravity and its lowest height."""
    height = heights[name]
    lowest = height.min()
    spots = flat[name][height <= lowest + band]
    # Only the objects some point of which is low enough and within reach of the band across gravity, found at once.
    near_low, near_high, bottoms = footprints
    spots_low, spots_high = box_corners(spots)
    candidate = ((near_low <= spots_high + reach) & (near_high >= spots_low - reach)).all(axis=1)
    candidate &= bottoms <= lowest + reach
    tree = None
    found: list[tuple[float, str]] = []
    for index in np.flatnonzero(candidate):
        other = objects[index]
        if other == name:
            continue
        low = heights[other] <= lowest + reach
        tree = kd_tree(spots) if tree is None else tree
        gap, _ = tree.query(flat[other][low], k=1, distance_upper_bound=reach)
        near = np.isfinite(gap)
        if not near.any():
            continue
        if elevation is not None and np.quantile(elevation[other][low][near], RAISED_QUANTILE) <= raised:
            continue  # Y's side reaching down to the table (an object beside this one), not a top it stands on
        if _inside_share(spots, flat[other], margin=reach) >= 0.5:
            found.append((float(heights[other][low][near].max()), other))
    if not found:
        return None
    top, other = max(found)
    return other, top


def _near_pairs(objects: list[str], boxes: Mapping[str, tuple], distance: float) -> list[tuple[str, str]]:
    """The pairs of ``objects`` (in the order of itertools.combinations) whose bounding boxes, grown by
    ``distance``, overlap: all at once, so that the pairs far apart cost no Python step each."""
    if len(objects) < 2:
        return []
    low = np.array([boxes[name][0] for name in objects])
    high = np.array([boxes[name][1] for name in objects])
    first, second = np.triu_indices(len(objects), k=1)  # the order of combinations(objects, 2)
    overlap = ((np.maximum(low[first], low[second]) - distance
                <= np.minimum(high[first], high[second]) + distance).all(axis=1))
    return [(objects[i], objects[j]) for i, j in zip(first[overlap], second[overlap])]


def _clouds_touch(a: np.ndarray, b: np.ndarray, distance: float, box_a: tuple, box_b: tuple) -> bool:
    """Whether some point of ``a`` is within ``distance`` of some point of ``b`` (``box_a``, ``box_b``: their
    bounding boxes, low and high corners, computed once per object rather than once per pair)."""
    low = np.maximum(box_a[0], box_b[0]) - distance
    high = np.minimum(box_a[1], box_b[1]) + distance
    if (low > high).any():  # the bounding boxes, grown by the distance, do not overlap
        return False
    near_a, near_b = a[in_box(a, low, high)], b[in_box(b, low, high)]
    if len(near_a) == 0 or len(near_b) == 0:
        return False
    gap, _ = kd_tree(near_a).query(near_b, k=1, distance_upper_bound=distance * (1 + 1e-9))
    return bool(np.isfinite(gap).any())


def _touches_plane(points: np.ndarray, plane: Plane, up: np.ndarray, table_distance: float) -> bool:
    """Whether the lowest of ``points``, measured from ``plane`` along gravity, is within ``table_distance`` of it
    (never when gravity lies in the plane: it supports nothing)."""
    along_gravity = _along_gravity(points, plane, up)  # distance from each point down to the plane
    return bool(along_gravity.min() <= table_distance and np.median(along_gravity) > -table_distance)


def _along_gravity(points: np.ndarray, plane: Plane, up: np.ndarray) -> np.ndarray:
    """Each of ``points``' distance above ``plane`` along gravity (-inf everywhere when gravity lies in the plane)."""
    slope = np.asarray(plane.normal) @ up
    if abs(slope) < 1e-6:
        return np.full(len(points), -np.inf)
    return plane.signed_distance(points) / slope


def _horizontal_basis(up: np.ndarray) -> np.ndarray:
    """A (3, 2) orthonormal basis of the plane normal to ``up``."""
    helper = np.eye(3)[np.argmin(np.abs(up))]
    first = np.cross(up, helper)
    first /= np.linalg.norm(first)
    return np.column_stack([first, np.cross(up, first)])


def _over(centre: np.ndarray, points: np.ndarray, basis: np.ndarray) -> bool:
    """Whether ``centre`` projected along gravity falls in the convex hull of ``points`` projected the same way."""
    return _over_flat(centre @ basis, np.asarray(points, dtype=float) @ basis)


def _over_flat(spot: np.ndarray, flat: np.ndarray) -> bool:
    """Whether the point ``spot`` (2,) falls in the convex hull of the points ``flat`` (n, 2)."""
    return _inside_share(spot[None, :], flat) == 1.0


def _inside_share(spots: np.ndarray, flat: np.ndarray, margin: float = 0.0) -> float:
    """The share of ``spots`` (m, 2) that fall in the convex hull of the points ``flat`` (n, 2), at least
    ``margin`` inside its edge."""
    try:
        hull = ConvexHull(flat)
    except (QhullError, ValueError):  # fewer than three points, or all on a line: no footprint to stand on
        return 0.0
    inside = (spots @ hull.equations[:, :2].T + hull.equations[:, 2] <= 1e-9 - margin).all(axis=1)
    return float(inside.mean())
