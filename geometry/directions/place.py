"""Where a held object is put down (pick and place, put on top, take down): a spot on the top face of the object it
is put on, clear of everything standing there.

The paper applies a move's T to the pose of its object. For a place onto a plate or a cup that pose is the middle
of its top, and so is the spot here; for a table it is the middle of the table, which may be out of the arm's reach
or taken by other objects, while a person taking an orange down from a board puts it on the table beside the board.
So a top LARGE_TOP times the main's footprint across or more is placed on at the spot nearest to the main where the
main's footprint lies on the top. Either spot must keep the main's footprint ``clearance`` from everything standing
on the top: the direction method's radius, the space the hand needs around the object it holds (the paper's
"hardware dependent" radius). Nothing then stands within the hand's radius of the spot, so it is approached straight
from above, whatever the direction method finds around the whole object (a plate whose bottom the camera does not
see has every direction forbidden by the board it lies on: its rim is taken for the side near the board).

Frames and units: the clouds' frame, metres; ``up`` a unit vector against gravity in that frame.
"""

from __future__ import annotations

from typing import Mapping

import numpy as np
from scipy.spatial import cKDTree

#: A top at least this many times the main's footprint across (in its narrower direction) is large.
LARGE_TOP = 4.0
#: Points this far (m) below the secondary's top height belong to its top face; the top height is this quantile of
#: its points' heights (a perceived table holds a few stray points of the objects on it, up to 2 cm above it).
TOP_BAND = 0.01
TOP_SHARE = 0.99
#: The spacing (m) of the candidate spots on the top.
GRID = 0.01
#: A point this far (m) above the top belongs to something standing on it.
STANDING = 0.005
#: At most this many candidate spots: a larger top is searched on a coarser grid (bounded time and memory).
MAX_SPOTS = 250_000
#: The share of the footprint's radius around a spot that must lie on the top (so the main's centre of mass does).
SUPPORTED = 0.5


def place_spot(clouds: Mapping[str, np.ndarray], target: str, main: str, up: np.ndarray,
               clearance: float) -> np.ndarray | None:
    """The spot (3,, on the top face of ``target``) to put ``main`` down on, both named clouds of ``clouds``
    ({object id: (N, 3) points}), its footprint ``clearance`` metres from everything standing on the top: the middle
    of a small top, the free spot nearest to the main on a large one; None when there is no such spot."""
    flat = _horizontal_basis(up)
    top_points, height = _top_face(clouds[target], up)
    top = top_points @ flat.T  # (n, 2) on the horizontal plane
    own = clouds[main] @ flat.T
    centre = own.mean(axis=0)
    radius = float(np.linalg.norm(own - centre, axis=1).max())  # the footprint's circumscribed circle
    if np.ptp(top, axis=0).min() < LARGE_TOP * 2 * radius:  # a small top: its middle (the paper's pose)
        spots = top.mean(axis=0)[None]
    else:
        spots, spacing = _grid_on(top)
        spots = spots[_supported(spots, cKDTree(top), SUPPORTED * radius, spacing)]
    standing = [points[points @ up > height + STANDING] for name, points in clouds.items()
                if name not in (target, main)]
    standing = np.concatenate(standing) if standing else np.zeros((0, 3))
    if len(standing) and len(spots):
        gaps, _ = cKDTree(standing @ flat.T).query(spots, distance_upper_bound=radius + clearance)
        spots = spots[np.isinf(gaps)]
    if len(spots) == 0:
        return None
    best = spots[int(np.argmin(np.linalg.norm(spots - centre, axis=1)))]
    return best @ flat + height * up


def _horizontal_basis(up: np.ndarray) -> np.ndarray:
    """Two unit vectors (2, 3) perpendicular to ``up`` and to each other."""
    helper = np.array([1.0, 0.0, 0.0]) if abs(up[0]) < 0.9 else np.array([0.0, 1.0, 0.0])
    first = np.cross(up, helper)
    first /= np.linalg.norm(first)
    return np.array([first, np.cross(up, first)])


def _top_face(points: np.ndarray, up: np.ndarray) -> tuple[np.ndarray, float]:
    """The points of the top face (within TOP_BAND below its height along ``up``) and its height: the TOP_SHARE
    quantile of the heights, so that a few stray points above it (from perception) do not lift it."""
    heights = points @ up
    height = float(np.quantile(heights, TOP_SHARE))
    return points[heights >= height - TOP_BAND], height


def _grid_on(top: np.ndarray) -> tuple[np.ndarray, float]:
    """The spots (m, 2) GRID apart (coarser where MAX_SPOTS needs it) over the top's bounding box that have a point
    of the top within one spacing, and the spacing (m)."""
    low, high = top.min(axis=0), top.max(axis=0)
    spacing = max(GRID, float(np.sqrt(np.prod(high - low + GRID) / MAX_SPOTS)))
    counts = np.floor((high - low) / spacing).astype(int) + 1
    xs, ys = (low[axis] + spacing * np.arange(counts[axis]) for axis in (0, 1))
    spots = np.column_stack([grid.ravel() for grid in np.meshgrid(xs, ys, indexing="ij")])
    near, _ = cKDTree(top).query(spots, distance_upper_bound=spacing)
    return spots[np.isfinite(near)], spacing


def _supported(spots: np.ndarray, top: cKDTree, reach: float, spacing: float) -> np.ndarray:
    """Whether the top lies under eight points ``reach`` around each spot (within ``spacing`` of each)."""
    turns = np.linspace(0, 2 * np.pi, 8, endpoint=False)
    ring = reach * np.column_stack([np.cos(turns), np.sin(turns)])
    ok = np.ones(len(spots), dtype=bool)
    for offset in ring:
        near, _ = top.query(spots + offset, distance_upper_bound=spacing)
        ok &= np.isfinite(near)
    return ok
