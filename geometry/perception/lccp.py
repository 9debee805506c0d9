"""Locally Convex Connected Patches (LCCP, Stein et al. 2014) over supervoxels, as PCL's ``LCCPSegmentation`` does it.

Supervoxels are joined across every adjacency whose connection is convex (and smooth); the segments are the
connected components of that graph. The supervoxels must come from a cloud in the camera frame (normals towards
the camera, see ``geometry.perception.supervoxels``).

Parameters (PCL's names and meanings; defaults of PCL's class and of its LCCP example):

- ``concavity_tolerance_threshold`` (10 degrees): a concave connection is still accepted when the two normals
  differ by less than this angle; below 0 nothing is merged.
- ``smoothness_threshold`` (0.1, in units of ``voxel_resolution``) with ``use_smoothness_check`` (True, as the
  example calls ``setSmoothnessCheck(true, ...)``): a connection is rejected when the step between the patches,
  ``min(|(c_s - c_t) . n_s|, |(c_t - c_s) . n_t|)``, exceeds ``|n_s x n_t| * seed_resolution +
  smoothness_threshold * voxel_resolution``.
- ``use_sanity_criterion`` (False): reject connections whose patches do not meet along a line across which
  convexity is defined (angle between ``n_s x n_t`` and ``c_s - c_t`` below ``60 / (1 + exp(-0.25 * (a - 25)))``
  degrees, ``a`` the normals' angle).
- ``use_extended_convexity`` (False): PCL's ``k_factor = 1``: a convex connection counts only if the two
  supervoxels share a neighbour to which both have convex connections.
- ``min_segment_size`` (0, in supervoxels): segments of at most this many supervoxels are merged into their
  largest neighbouring segment, repeatedly, as PCL's ``mergeSmallSegments`` (isolated segments stay).

Convexity (PCL's ``connIsConvex``): with ``d = c_s - c_t``, the connection is convex when
``angle(d, n_s) - angle(d, n_t) <= 0``. The test is symmetric in the two supervoxels, so PCL's edge direction does
not matter; segment numbering may differ from PCL's, the partition does not.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from scipy import sparse
from scipy.sparse.csgraph import connected_components

from geometry.perception.supervoxels import SupervoxelParams, Supervoxels
from reasoner.errors import CloudError


@dataclass(frozen=True)
class LCCPParams:
    """LCCP parameters with PCL's names (see the module docstring); angles in degrees."""

    concavity_tolerance_threshold: float = 10.0
    smoothness_threshold: float = 0.1
    use_smoothness_check: bool = True
    use_sanity_criterion: bool = False
    use_extended_convexity: bool = False
    min_segment_size: int = 0

    def __post_init__(self) -> None:
        if not np.isfinite(self.concavity_tolerance_threshold):
            raise CloudError("lccp: concavity_tolerance_threshold must be a finite number of degrees")
        if not (np.isfinite(self.smoothness_threshold) and self.smoothness_threshold >= 0):
            raise CloudError("lccp: smoothness_threshold must be a non-negative number")
        if int(self.min_segment_size) != self.min_segment_size or self.min_segment_size < 0:
            raise CloudError("lccp: min_segment_size must be a non-negative whole number of supervoxels")


def _angle(u: np.ndarray, v: np.ndarray) -> np.ndarray:
    """Row-wise angle in degrees between vectors (PCL's getAngle3D: acos of the clipped normalised dot)."""
    # As Eigen's normalized(): a zero vector stays zero (angle 90 degrees); NaN propagates and compares false.
    length = np.linalg.norm(u, axis=1) * np.linalg.norm(v, axis=1)
    with np.errstate(invalid="ignore", divide="ignore"):
        cosine = np.where(length == 0, 0.0, np.einsum("ij,ij->i", u, v) / length)
    return np.degrees(np.arccos(np.clip(cosine, -1.0, 1.0)))


def convex_connections(sv: Supervoxels, voxel_resolution: float, seed_resolution: float,
                       params: LCCPParams = LCCPParams()) -> np.ndarray:
    """(E,) bool: whether each pair in ``sv.adjacency`` is a convex (and smooth, sane) connection."""
    if len(sv.adjacency) == 0:
        return np.zeros(0, dtype=bool)
    if params.concavity_tolerance_threshold < 0:
        return np.zeros(len(sv.adjacency), dtype=bool)
    s, t = sv.adjacency[:, 0], sv.adjacency[:, 1]
    ns, nt = sv.normals[s], sv.normals[t]
    t_to_s = sv.centroids[s] - sv.centroids[t]
    normal_angle = _angle(ns, nt)
    cross = np.cross(ns, nt)
    ok = np.ones(len(s), dtype=bool)
    if params.use_smoothness_check:
        expected = np.linalg.norm(cross, axis=1) * seed_resolution
        step = np.minimum(np.abs(np.einsum("ij,ij->i", t_to_s, ns)), np.abs(np.einsum("ij,ij->i", -t_to_s, nt)))
        ok &= ~(step > expected + params.smoothness_threshold * voxel_resolution)  # NaN: not rejected, as PCL
    convex = np.ones(len(s), dtype=bool)
    if params.use_sanity_criterion:
        intersection = _angle(cross, t_to_s)
        min_intersection = np.where(intersection < 90.0, intersection, 180.0 - intersection)
        threshold = 60.0 / (1.0 + np.exp(-0.25 * (normal_angle - 25.0)))
        convex &= ~(min_intersection < threshold)
    is_convex_geometry = (_angle(t_to_s, ns) - _angle(t_to_s, nt)) <= 0
    convex &= is_convex_geometry | (normal_angle < params.concavity_tolerance_threshold)
    return convex & ok


def lccp(sv: Supervoxels, voxel_resolution: float = SupervoxelParams.voxel_resolution,
         seed_resolution: float = SupervoxelParams.seed_resolution, params: LCCPParams = LCCPParams(),
         convex: np.ndarray | None = None) -> np.ndarray:
    """(S,) segment index (0, 1, ...) of each supervoxel; pass the resolutions the supervoxels were made with, and
    ``convex`` if ``convex_connections`` of these arguments is already known."""
    count = len(sv)
    if count == 0:
        return np.zeros(0, dtype=int)
    if convex is None:
        convex = convex_connections(sv, voxel_resolution, seed_resolution, params)
    edges = sv.adjacency
    valid = convex.copy()
    if params.use_extended_convexity and len(edges):
        # k = 1: a convex edge stays valid only with a common neighbour reached by convex edges from both ends.
        c = edges[convex]
        graph = sparse.coo_matrix((np.ones(len(c)), (c[:, 0], c[:, 1])), shape=(count, count))
        graph = (graph + graph.T).tocsr()
        common = np.asarray((graph @ graph)[edges[:, 0], edges[:, 1]]).ravel()
        valid &= common >= 1
    kept = edges[valid]
    graph = sparse.coo_matrix((np.ones(len(kept)), (kept[:, 0], kept[:, 1])), shape=(count, count))
    _, segments = connected_components(graph, directed=False)
    if params.min_segment_size > 0:
        segments = _merge_small_segments(segments, edges, int(params.min_segment_size))
    return _renumber(segments)


def _merge_small_segments(segments: np.ndarray, edges: np.ndarray, min_size: int) -> np.ndarray:
    """Merge segments of at most ``min_size`` supervoxels into their largest neighbour (PCL's mergeSmallSegments)."""
    segments = segments.copy()
    for _ in range(len(segments)):  # each pass removes at least one segment, or stops
        sizes = np.bincount(segments)
        pairs, _ = segment_adjacency(segments, edges)
        merged_into: dict[int, int] = {}
        filtered: set[int] = set()
        for label in np.unique(pairs[:, 0]) if len(pairs) else []:
            if sizes[label] > min_size:
                continue
            neighbours = pairs[pairs[:, 0] == label, 1]
            # PCL keeps the last neighbour (in label order) whose size is >= the best so far, starting from its own.
            best, best_size = label, sizes[label]
            for neighbour in neighbours:
                if sizes[neighbour] >= best_size:
                    best, best_size = neighbour, sizes[neighbour]
            if best != label and best not in filtered:
                merged_into[int(label)] = int(best)
                filtered.add(int(label))
        if not merged_into:
            break
        for label, target in merged_into.items():
            while target in merged_into:  # a chain of merges within one pass
                target = merged_into[target]
            segments[segments == label] = target
    return segments


def segment_adjacency(segment_of_sv: np.ndarray, edges: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Adjacent segment pairs (both directions, sorted) and the number of supervoxel adjacencies ``edges`` between
    them."""
    a, b = segment_of_sv[edges[:, 0]], segment_of_sv[edges[:, 1]]
    across = a != b
    first, second = np.r_[a[across], b[across]].astype(np.int64), np.r_[b[across], a[across]].astype(np.int64)
    if len(first) == 0:
        return np.zeros((0, 2), dtype=int), np.zeros(0, dtype=int)
    # One number per pair, in the pairs' lexicographic order (numpy's row-wise unique sorts rows far slower).
    low = min(first.min(), second.min())
    span = max(first.max(), second.max()) - low + 1
    codes, counts = np.unique((first - low) * span + (second - low), return_counts=True)
    return np.column_stack([codes // span + low, codes % span + low]), counts


def merged_adjacency(pairs: np.ndarray, shared: np.ndarray, label: int, into: int) -> tuple[np.ndarray, np.ndarray]:
    """What :func:`segment_adjacency` gives after segment ``label`` is merged into ``into``, from what it gave before
    (``pairs``, ``shared``): ``label`` renamed, the pairs between the two gone, the counts of pairs that become one
    added, in the same order. It costs what the pairs cost, not what the supervoxel adjacencies cost."""
    pairs = np.where(pairs == label, into, pairs)
    keep = pairs[:, 0] != pairs[:, 1]
    pairs, shared = pairs[keep], shared[keep]
    if len(pairs) == 0:
        return pairs, shared
    low = int(pairs.min())
    span = int(pairs.max()) - low + 1
    codes, inverse = np.unique((pairs[:, 0] - low) * span + (pairs[:, 1] - low), return_inverse=True)
    counts = np.bincount(inverse.reshape(-1), weights=shared, minlength=len(codes)).astype(shared.dtype)
    return np.column_stack([codes // span + low, codes % span + low]), counts


def _renumber(segments: np.ndarray) -> np.ndarray:
    """Number the segments 0, 1, ... in the order of their first supervoxel."""
    _, first, inverse = np.unique(segments, return_index=True, return_inverse=True)
    rank = np.empty(len(first), dtype=int)
    rank[np.argsort(first)] = np.arange(len(first))
    return rank[inverse]
