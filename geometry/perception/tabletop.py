"""The table and the objects from LCCP's segments: a step after LCCP that uses the table plane LCCP does not know.

LCCP (``geometry.perception.lccp``) sees only local convexity, and where an object stands on a surface it is fragile, in PCL
as here (``benchmarks/compare_pcl.py`` gives the same segments). The voxel normals there come from a
neighbourhood spanning both surfaces (PCL's two-ring), so they point half-way between the table's normal and the
object's face; the supervoxels of these voxels are concave to both, and they become a thin segment of their own,
a "foot" (the bottom strip of a box along the table, or of a box standing on another); and one convex connection
between an object's patch and a table patch, where two faces and the table meet, joins the whole object to the
table. This step splits the table from the objects, splits objects joined by a weak link
(``geometry.perception.weak_links``) and gives the feet back to their objects. Camera frame of the supervoxels, metres;
heights are signed distances to the table plane (positive on the camera's side).

1. The table's supervoxels: those of the table segments (LCCP segments with at least ``table_fraction`` of their
   voxels within ``plane_distance`` of the RANSAC plane) that lie on the plane (median voxel height at most
   ``plane_distance``) with a normal within ``table_angle`` of the plane's, and those below it (the table's own
   edge faces). The other supervoxels of table segments that lie on the plane (tilted normals: where an object
   meets the table) become pieces of one supervoxel each.
2. The objects: LCCP's segments without the table, i.e. the connected components of the adjacencies between
   the remaining supervoxels of one LCCP segment; an object LCCP joined to the table is so split from it.
   Given LCCP's convex connections, a component joined only through a weak link is split
   (``geometry.perception.weak_links``).
3. Feet: a component that is thin along gravity (its voxel heights' ``foot_quantile`` and ``1 - foot_quantile``
   quantiles at most ``foot_height`` apart) and borders a component rising higher (a larger ``foot_quantile``
   height) is merged into the one of those it shares the most supervoxel adjacencies with, lowest first, until
   none is left. A lone flat component is kept, and so is a thin component with a flat top: at least
   ``flat_top_fraction`` of its voxels more than ``plane_distance`` above the plane with a normal within
   ``table_angle`` of the plane's, and at least ``flat_top_size`` supervoxels. A foot's voxel normals are mixed
   (their two-ring spans the table and the face), a board's, a plate's or a lying spoon's top faces up; without
   this, a thin object beside or under a taller one (a board beside an apple, a plate under a pedestal) was merged
   into it.
3b. Flat tops: adjacent components that both have a flat top (as in 3, of any size) at the same height (the
   medians of their facing-up voxels' heights at most ``plane_distance`` apart) are joined: one surface the
   weak-link split cut where it narrows (a board's rim around the plate on it).
4. A component with at least ``table_fraction`` of its voxels at most ``plane_distance`` above the plane (or
   below it) is table, as in step 1 for LCCP's segments.
5. Components of at most ``min_segment_size`` supervoxels are merged into their largest neighbouring component,
   the table included (LCCP's small-segment rule, again, on the pieces the split made); such a component with no
   neighbour at all is no object (sparse voxels at a grazing angle, cut off by the gaps between the rays) and its
   voxels go to none.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Sequence

import numpy as np
from scipy import sparse
from scipy.sparse.csgraph import connected_components

from geometry.perception.lccp import merged_adjacency, segment_adjacency
from geometry.perception.table_plane import DEFAULT_DISTANCE, Plane
from geometry.perception.supervoxels import Supervoxels
from geometry.perception.weak_links import WeakLinkParams, split_weak_links
from reasoner.errors import CloudError


@dataclass(frozen=True)
class TabletopParams:
    """Parameters of the table and object split (see the module docstring); lengths in metres, angles in degrees.

    ``foot_height`` None means ``4 * voxel_resolution``: the voxels whose normals mix the table's and the face's
    are those whose two-ring neighbourhood (two voxels each way along each camera axis, up to 2 * sqrt(3) = 3.5
    voxels along gravity) reaches the table, and their supervoxels reach a little higher. ``plane_distance`` is
    also the RANSAC inlier distance of the pipeline (``geometry.perception.table_plane.DEFAULT_DISTANCE``).
    ``flat_top_fraction`` and ``flat_top_size`` tell a thin object with a flat top from a foot (module docstring,
    step 3): measured, at most 25 % of a foot's voxels face up, at least 52 % of a board's, plate's or lying
    spoon's."""

    plane_distance: float = DEFAULT_DISTANCE
    table_fraction: float = 0.8
    table_angle: float = 30.0
    foot_height: float | None = None
    foot_quantile: float = 0.9
    flat_top_fraction: float = 0.4
    flat_top_size: int = 5
    min_segment_size: int = 2

    def __post_init__(self) -> None:
        if not (np.isfinite(self.plane_distance) and self.plane_distance > 0):
            raise CloudError("tabletop: plane_distance must be a positive number of metres")
        if not 0 < self.table_fraction <= 1 or not 0 < self.foot_quantile <= 1:
            raise CloudError("tabletop: table_fraction and foot_quantile must lie in (0, 1]")
        if not 0 <= self.flat_top_fraction <= 1:
            raise CloudError("tabletop: flat_top_fraction must lie in [0, 1]")
        if int(self.flat_top_size) != self.flat_top_size or self.flat_top_size < 0:
            raise CloudError("tabletop: flat_top_size must be a non-negative whole number of supervoxels")
        if not 0 <= self.table_angle <= 90:
            raise CloudError("tabletop: table_angle must lie in [0, 90] degrees")
        if self.foot_height is not None and not (np.isfinite(self.foot_height) and self.foot_height >= 0):
            raise CloudError("tabletop: foot_height must be a non-negative number of metres")
        if int(self.min_segment_size) != self.min_segment_size or self.min_segment_size < 0:
            raise CloudError("tabletop: min_segment_size must be a non-negative whole number of supervoxels")


def table_segments(segment_of_sv: np.ndarray, owner: np.ndarray, height: np.ndarray, plane_distance: float,
                   table_fraction: float) -> np.ndarray:
    """The LCCP segments with at least ``table_fraction`` of their voxels within ``plane_distance`` of the plane;
    ``owner`` and ``height`` give the supervoxel and the signed plane distance of each owned voxel."""
    voxel_segment = segment_of_sv[owner]
    on_plane = np.abs(height) <= plane_distance
    total = np.bincount(voxel_segment, minlength=int(segment_of_sv.max()) + 1)
    inliers = np.bincount(voxel_segment, weights=on_plane, minlength=len(total))
    return np.flatnonzero((total > 0) & (inliers >= table_fraction * total))


def split_table(sv: Supervoxels, segment_of_sv: np.ndarray, plane: Plane, voxel_resolution: float,
                params: TabletopParams = TabletopParams(), convex: np.ndarray | None = None,
                weak_links: WeakLinkParams | None = None) -> np.ndarray:
    """(V,) object of each voxel of ``sv``: 0 the table, 1, 2, ... the objects, -1 none (see the module docstring).

    ``segment_of_sv`` is LCCP's result, ``plane`` the table plane in the camera frame; with ``convex`` (LCCP's
    convex connections of ``sv.adjacency``) the objects are also split at weak links before the feet merge."""
    count = len(sv)
    owned = sv.voxel_owner >= 0
    owner = sv.voxel_owner[owned]
    height = plane.signed_distance(sv.voxel_centroids[owned])
    table_segs = table_segments(segment_of_sv, owner, height, params.plane_distance, params.table_fraction)
    if len(table_segs) == 0:
        raise CloudError(f"no table plane: no segment has {params.table_fraction:.0%} of its voxels within "
                         f"{params.plane_distance} m of the dominant plane")
    (median,) = _group_quantiles(owner, height, count, [0.5])
    normal_angle = np.degrees(np.arccos(np.clip(sv.normals @ np.asarray(plane.normal), -1.0, 1.0)))
    in_table_segment = np.isin(segment_of_sv, table_segs)
    flat = (median <= params.plane_distance) & ~(normal_angle > params.table_angle)  # NaN normals: flat
    table = in_table_segment & (flat | (median < -params.plane_distance))

    # Supervoxels LCCP put in the table that lie on the plane with a tilted normal sit where an object meets the
    # table: each is a piece of its own, to be given to the object beside it, not a chain along the table.
    junction = in_table_segment & ~table & (median <= params.plane_distance)
    edges = sv.adjacency
    s, t = edges[:, 0], edges[:, 1]
    free = ~table & ~junction
    keep = free[s] & free[t] & (segment_of_sv[s] == segment_of_sv[t])
    graph = sparse.coo_matrix((np.ones(int(keep.sum())), (s[keep], t[keep])), shape=(count, count))
    _, component = connected_components(graph, directed=False)
    component = component + 1
    component[table] = 0
    if convex is not None:
        component = split_weak_links(component, edges, convex, weak_links or WeakLinkParams())
    foot_height = 4.0 * voxel_resolution if params.foot_height is None else params.foot_height
    off_table = ~table[owner]
    above, above_height = owner[off_table], height[off_table]
    # A voxel of a flat top: above the table, facing up (the thin objects' tops; a foot's normals are mixed).
    voxel_angle = np.degrees(np.arccos(np.clip(sv.voxel_normals[owned][off_table] @ np.asarray(plane.normal),
                                               -1.0, 1.0)))
    facing_up = (above_height > params.plane_distance) & (voxel_angle <= params.table_angle)
    component = _join_flat_tops(component, edges, above, above_height, facing_up, params.flat_top_fraction,
                                params.plane_distance)
    component = _merge_feet(component, edges, above, above_height, params.foot_quantile, foot_height,
                            facing_up, params.flat_top_fraction, int(params.flat_top_size), params.plane_distance)
    # What is left on the plane (or below it: the table's own edge faces) is table, as LCCP's table segments are.
    level = np.bincount(component[above], weights=above_height <= params.plane_distance,
                        minlength=int(component.max()) + 1)
    flat_components = np.flatnonzero(level >= params.table_fraction * np.bincount(component[above],
                                                                                  minlength=len(level)))
    component[np.isin(component, flat_components[flat_components > 0])] = 0
    if params.min_segment_size > 0:
        component = _merge_small(component, edges, int(params.min_segment_size))
        # A piece that small with no neighbour at all is no object: sparse voxels at a grazing angle (the far
        # edge of a top face), cut off from their surface by the gaps between the rays.
        sizes = np.bincount(component)
        isolated = np.setdiff1d(np.flatnonzero((sizes > 0) & (sizes <= params.min_segment_size)),
                                segment_adjacency(component, edges)[0][:, 0])
        component[np.isin(component, isolated[isolated > 0])] = -1
    labels = np.unique(component[component > 0])
    renumber = np.zeros(int(component.max()) + 2, dtype=int)
    renumber[labels] = np.arange(1, len(labels) + 1)
    renumber[-1] = -1
    voxel_object = np.full(len(sv.voxel_owner), -1)
    voxel_object[owned] = renumber[component][owner]
    return voxel_object


def _group_quantiles(group: np.ndarray, values: np.ndarray, count: int, quantiles: Sequence[float]
                     ) -> list[np.ndarray]:
    """For each of ``quantiles``, the (count,) quantile of ``values`` within each group (NaN for an empty group);
    one sort serves them all, as numpy has no grouped quantile. One group (a grown component's figures, many times a
    frame) takes its order statistics by partition, without the sort."""
    if count == 1:
        values = values[group == 0]
        if len(values) == 0:
            return [np.full(1, np.nan) for _ in quantiles]
        picks = [int(np.floor(q * (len(values) - 1))) for q in quantiles]
        ranked = np.partition(values, sorted(set(picks)))
        return [ranked[[pick]].astype(float) for pick in picks]
    order = np.lexsort((values, group))
    sorted_group, sorted_values = group[order], values[order]
    starts = np.searchsorted(sorted_group, np.arange(count))
    ends = np.searchsorted(sorted_group, np.arange(count), side="right")
    filled = ends > starts
    results = []
    for q in quantiles:
        result = np.full(count, np.nan)
        pick = starts[filled] + np.floor(q * (ends[filled] - starts[filled] - 1)).astype(int)
        result[filled] = sorted_values[pick]
        results.append(result)
    return results


def _merge_feet(component: np.ndarray, edges: np.ndarray, voxel_sv: np.ndarray, voxel_height: np.ndarray,
                quantile: float, foot_height: float, facing_up: np.ndarray | None = None,
                flat_top_fraction: float = 1.0, flat_top_size: int = 0, level_distance: float = 0.0) -> np.ndarray:
    """Merge each object component whose voxel heights' ``quantile`` and ``1 - quantile`` quantiles are at most
    ``foot_height`` apart into the neighbouring object component that rises higher and shares the most
    adjacencies with it, lowest first, until none is left (component 0 is the table; ``voxel_sv`` and
    ``voxel_height`` list the objects' voxels). With ``facing_up`` (per listed voxel), a component of at least
    ``flat_top_size`` supervoxels with at least ``flat_top_fraction`` of its voxels facing up has a flat top and
    is no foot, unless the top of a neighbouring object (its ``quantile`` height) lies within ``level_distance`` of
    that flat top (the median height of its facing-up voxels): then it is that neighbour's top surface around the
    foot of an object standing on it (a box on a box), and a foot."""
    component = component.copy()
    count = int(component.max()) + 1
    voxel_label = component[voxel_sv]
    top, bottom = _group_quantiles(voxel_label, voxel_height, count, [quantile, 1.0 - quantile])
    if facing_up is not None:
        sizes = np.bincount(voxel_label, minlength=count)
        up = np.bincount(voxel_label, weights=facing_up, minlength=count)
        supervoxels = np.bincount(component, minlength=count)[:count]
        (level,) = _group_quantiles(voxel_label[facing_up], voxel_height[facing_up], count, [0.5])
    # One merge at a time, lowest first, as the rule says; after each only the grown component's figures and the
    # adjacency of its pairs are computed again (a merge changes no other), which keeps this linear in the
    # components.
    pairs, shared = segment_adjacency(component, edges)
    for _ in range(count):
        thin = top - bottom <= foot_height
        if facing_up is not None:
            flat = (up >= flat_top_fraction * np.maximum(sizes, 1)) & (up > 0) & (supervoxels >= flat_top_size)
        if facing_up is not None and flat.any():
            objects = pairs[(pairs[:, 1] > 0) & flat[pairs[:, 0]]]
            level_with = objects[np.abs(top[objects[:, 1]] - level[objects[:, 0]]) <= level_distance, 0]
            flat[level_with] = False
            thin &= ~flat
        labels = np.flatnonzero(thin)
        labels = labels[labels > 0]
        merged = None
        for label in labels[np.argsort(top[labels])]:  # lowest first
            mine = (pairs[:, 0] == label) & (pairs[:, 1] > 0)
            mine[mine] = top[pairs[mine, 1]] > top[label]
            if mine.any():
                merged = label, pairs[mine, 1][np.argmax(shared[mine])]
                break
        if merged is None:
            break
        label, into = merged
        component[component == label] = into
        pairs, shared = merged_adjacency(pairs, shared, label, into)
        voxel_label[voxel_label == label] = into
        heights = voxel_height[voxel_label == into]
        (top[into],), (bottom[into],) = _group_quantiles(np.zeros(len(heights), dtype=int), heights, 1,
                                                         [quantile, 1.0 - quantile])
        top[label] = bottom[label] = np.nan
        if facing_up is not None:
            for figures in (sizes, up, supervoxels):
                figures[into] += figures[label]
                figures[label] = 0
            flat_heights = voxel_height[(voxel_label == into) & facing_up]
            (level[into],), = _group_quantiles(np.zeros(len(flat_heights), dtype=int), flat_heights, 1, [0.5])
            level[label] = np.nan
    return component


def _join_flat_tops(component: np.ndarray, edges: np.ndarray, voxel_sv: np.ndarray, voxel_height: np.ndarray,
                    facing_up: np.ndarray, flat_top_fraction: float, plane_distance: float) -> np.ndarray:
    """Join adjacent object components that both have a flat top (at least ``flat_top_fraction`` of their voxels
    ``facing_up``) at the same height (the medians of their facing-up voxels' heights at most ``plane_distance``
    apart): one flat surface that the weak-link split cut where it narrows (a board's rim around a plate on it)."""
    component = component.copy()
    for _ in range(int(component.max()) + 1):
        count = int(component.max()) + 1
        labels = component[voxel_sv]
        sizes = np.bincount(labels, minlength=count)
        up = np.bincount(labels, weights=facing_up, minlength=count)
        flat = (sizes > 0) & (up >= flat_top_fraction * np.maximum(sizes, 1)) & (up > 0)
        flat[0] = False
        if flat.sum() < 2:
            break
        (level,) = _group_quantiles(labels[facing_up], voxel_height[facing_up], count, [0.5])
        pairs, _ = segment_adjacency(component, edges)
        pairs = pairs[(pairs[:, 0] < pairs[:, 1]) & flat[pairs[:, 0]] & flat[pairs[:, 1]]]
        pairs = pairs[np.abs(level[pairs[:, 0]] - level[pairs[:, 1]]) <= plane_distance]
        if not len(pairs):
            break
        component[component == pairs[0, 1]] = pairs[0, 0]
    return component


def _merge_small(component: np.ndarray, edges: np.ndarray, min_size: int) -> np.ndarray:
    """Merge components of at most ``min_size`` supervoxels (the table, 0, excepted) into their largest neighbour."""
    component = component.copy()
    for _ in range(int(component.max()) + 1):
        sizes = np.bincount(component)
        pairs, _ = segment_adjacency(component, edges)
        small = [label for label in np.unique(pairs[:, 0]) if label > 0 and sizes[label] <= min_size] \
            if len(pairs) else []
        if not small:
            break
        label = small[0]
        neighbours = pairs[pairs[:, 0] == label, 1]
        target = neighbours[np.argmax(sizes[neighbours])]
        if sizes[target] < sizes[label]:
            break
        component[component == label] = target
    return component
