"""Voxel Cloud Connectivity Segmentation (VCCS supervoxels, Papon et al. 2013) as PCL's SupervoxelClustering does.

The cloud must be in the camera frame (metres, camera at the origin): voxel normals are flipped towards the
viewpoint (0, 0, 0), as PCL's ``flipNormalTowardsViewpoint`` does, and LCCP's convexity test relies on that.

Parameters (PCL's names and meanings; the defaults are those of PCL's LCCP example,
``examples/segmentation/example_lccp_segmentation.cpp``, which is the pipeline this project follows):

- ``voxel_resolution`` (0.0075 m): edge of the octree voxels the cloud is binned into. Voxels are adjacent when
  their keys differ by at most one in each axis (the 26-neighbourhood of ``OctreePointCloudAdjacency``).
- ``seed_resolution`` (0.03 m): edge of the coarser grid whose occupied cells give one seed each (the voxel
  nearest the cell's centre); it sets the size of the supervoxels.
- ``color_importance`` (0.0): weight of the colour distance (Euclidean RGB distance / 255) in the clustering
  distance. PCL's class default is 0.1; the LCCP example uses 0.0.
- ``spatial_importance`` (1.0): weight of the spatial distance (metres / ``seed_resolution``). Class default 0.4.
- ``normal_importance`` (4.0): weight of ``1 - |n1 . n2|``. Class default 1.0.

Behaviour followed from PCL 1.13 (``supervoxel_clustering.hpp``, ``octree_pointcloud_adjacency.hpp``):

- voxel keys are ``floor((p - min) / voxel_resolution)`` with ``min`` the corner of the octree's cube: the
  cloud's bounding box centred in a cube of a power of two voxels (``getKeyBitSize``); voxels with no neighbour
  but themselves stay (PCL 1.13 no longer drops them);
- a voxel's data is the mean of its points (position, colour); its normal is the smallest-eigenvalue eigenvector
  of the covariance of the voxel centroids listed as: the voxel, then for each neighbour the neighbour and all
  the neighbour's neighbours (duplicates included, so the weights are ``I + A + A @ A`` with ``A`` the adjacency
  including self-loops), flipped towards the viewpoint; it is NaN (as PCL's eigen33 makes it) when that
  neighbourhood is a single point or a line, and such a voxel is never claimed by a supervoxel (PCL's NaN
  distances compare false), except as a seed;
- seed cells are the occupied cells of a search octree of ``seed_resolution`` grown point by point over the voxel
  centroids in octree order (``adoptBoundingBoxToPoint``), taken in that octree's depth-first order;
- seeds are kept only if more than ``0.05 * pi * (seed_resolution / 2)**2 / voxel_resolution**2`` voxels lie
  within ``seed_resolution / 2`` of them;
- ``int(1.8 * seed_resolution / voxel_resolution) - 1`` expansion rounds; in each, every supervoxel in turn (seed
  order) offers itself to the neighbours of the voxels it holds at its turn, a voxel goes to an offer with a smaller
  distance than the one it holds (distances are not recomputed when the owner's centroid moves: PCL's "shortcut"),
  and voxels taken in a turn are expanded from in the next round; then empty supervoxels are removed and the
  centroids updated (mean position and colour, normalised sum of voxel normals);
- in the first round the centroids are not yet computed (PCL's helpers start from a zero centroid), so every
  neighbour of a seed has the same distance for every seed and goes to the first seed, in seed order, that
  reaches it; a seed's own distance is PCL's float maximum, so a seed next to an earlier seed's voxels is taken.

The expansion is replayed in PCL's order exactly, in compiled loops (geometry/perception/supervoxel_loops.py);
distances are computed in float32 as PCL's are, the centroids' sums in float64 (PCL sums in float32 in the order of
its leaf pointers), so exact ties may break differently. Measured against PCL 1.13 by ``benchmarks/compare_pcl.py``
(adjusted Rand index of the final LCCP labels; docs/perception.md). ``use_single_camera_transform`` and
supervoxel refinement, both off in PCL's LCCP example, are not implemented; neither are user-supplied normals.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from scipy import sparse
from scipy.spatial import cKDTree

from geometry.arrays import box_corners, cell_numbers, finite_rows
from geometry.perception import supervoxel_loops
from reasoner.errors import CloudError

#: Voxels along the side of the adjacency octree's cube at most: its voxel numbers (the side cubed) must fit in 64
#: bits, and its Morton codes hold 21 bits per axis. 2 ** 20 voxels of 7.5 mm are 7.9 km.
MAX_OCTREE_SIDE = 2**20
#: Cells of the adjacency grid up to which a dense table of them is used (4 bytes each).
DENSE_CELLS = 20_000_000


@dataclass(frozen=True)
class SupervoxelParams:
    """VCCS parameters with PCL's names (see the module docstring); lengths in metres."""

    voxel_resolution: float = 0.0075
    seed_resolution: float = 0.03
    color_importance: float = 0.0
    spatial_importance: float = 1.0
    normal_importance: float = 4.0

    def __post_init__(self) -> None:
        for name in ("voxel_resolution", "seed_resolution"):
            value = getattr(self, name)
            if not (np.isfinite(value) and value > 0):
                raise CloudError(f"supervoxels: {name} must be a positive number of metres, got {value}")
        if self.seed_resolution < self.voxel_resolution:
            raise CloudError("supervoxels: seed_resolution must not be smaller than voxel_resolution")
        for name in ("color_importance", "spatial_importance", "normal_importance"):
            value = getattr(self, name)
            if not (np.isfinite(value) and value >= 0):
                raise CloudError(f"supervoxels: {name} must be a non-negative number, got {value}")


@dataclass(frozen=True, eq=False)
class Supervoxels:
    """The supervoxels of one cloud, camera frame, metres.

    ``voxel_of_point`` (N,) maps each input point to its voxel (-1: not finite);
    ``voxel_owner`` (V,) maps each voxel to its supervoxel (-1: not reached by any). Supervoxel ``i`` has
    ``centroids[i]``, unit ``normals[i]`` (towards the camera), ``colors[i]`` (0-255) and PCL's label
    ``pcl_labels[i]`` (seed order, from 1). ``adjacency`` (E, 2) lists adjacent supervoxel pairs, i < j.
    """

    voxel_of_point: np.ndarray
    voxel_centroids: np.ndarray
    voxel_normals: np.ndarray
    voxel_colors: np.ndarray
    voxel_owner: np.ndarray
    centroids: np.ndarray
    normals: np.ndarray
    colors: np.ndarray
    pcl_labels: np.ndarray
    adjacency: np.ndarray

    def __len__(self) -> int:
        return len(self.centroids)

    @property
    def point_labels(self) -> np.ndarray:
        """(N,) supervoxel index of each input point, -1 for points in no supervoxel."""
        owner = np.append(self.voxel_owner, -1)
        return owner[self.voxel_of_point]


def supervoxels(points: np.ndarray, colors: np.ndarray | None = None,
                params: SupervoxelParams = SupervoxelParams()) -> Supervoxels:
    """Cluster ``points`` (N, 3, camera frame, metres; NaN rows ignored) and ``colors`` (N, 3, 0-255)."""
    points = np.asarray(points, dtype=float)
    if points.ndim != 2 or points.shape[1] != 3:
        raise CloudError(f"supervoxels: expected an N x 3 array of points, got shape {points.shape}")
    colors = np.zeros_like(points) if colors is None else np.asarray(colors, dtype=float)
    if colors.shape != points.shape:
        raise CloudError(f"supervoxels: colours have shape {colors.shape}, the points {points.shape}")
    finite = finite_rows(points)
    if not finite.any():
        raise CloudError("supervoxels: the cloud has no finite point")

    voxel_of_point, centroids, voxel_colors, adjacency, morton_order = _voxelise(points, colors, finite,
                                                                                 params.voxel_resolution)
    normals = _voxel_normals(centroids, adjacency)
    seeds = _seeds(centroids, morton_order, params)
    owner = _expand(centroids, normals, voxel_colors, adjacency, seeds, params)

    alive, index = np.unique(owner[owner >= 0], return_inverse=True)
    compact = np.full(len(owner), -1)
    compact[owner >= 0] = index
    figures, _ = supervoxel_loops.centroids_of(compact, len(alive), centroids, voxel_colors, normals)
    sv_centroids, sv_colors, sv_normals = figures[:, :3].copy(), figures[:, 3:6].copy(), figures[:, 6:].copy()
    return Supervoxels(
        voxel_of_point=voxel_of_point, voxel_centroids=centroids, voxel_normals=normals, voxel_colors=voxel_colors,
        voxel_owner=compact, centroids=sv_centroids, normals=sv_normals, colors=sv_colors,
        pcl_labels=alive + 1, adjacency=_supervoxel_adjacency(compact, adjacency),
    )


def _voxelise(points, colors, finite, resolution):
    """Bin the finite points into voxels; return voxel of each point, voxel means, colours, adjacency (CSR) and the
    voxels in PCL's leaf order."""
    low, high = box_corners(points[finite])
    corner = _adjacency_octree_corner(low, high, resolution)
    dims = np.floor((high - corner) / resolution).astype(np.int64) + 3  # keys from 1 (a margin for the offsets)
    if dims.prod() <= DENSE_CELLS:  # a dense table of the cells: no sort of the points
        table = np.full(int(dims.prod()), -1, dtype=np.int32)
        voxel_of_point, unique, centroids, voxel_colors, indptr, indices = supervoxel_loops.bin_points(
            points, colors, finite, corner, resolution, dims, table)
        adjacency = sparse.csr_matrix((np.ones(len(indices)), indices, indptr), shape=(len(unique), len(unique)))
    else:
        voxel_of_point, unique, centroids, voxel_colors, adjacency = _voxelise_sparse(points, colors, finite, corner,
                                                                                     resolution, dims)
    voxel_keys = np.column_stack([unique // (dims[1] * dims[2]), unique // dims[2] % dims[1], unique % dims[2]])
    morton_order = np.argsort(_morton(voxel_keys - 1), kind="stable")  # PCL's leaf (and centroid) order
    return voxel_of_point, centroids, voxel_colors, adjacency, morton_order


def _voxelise_sparse(points, colors, finite, corner, resolution, dims):
    """What supervoxel_loops.bin_points gives, for a cloud whose cells are too many for a table: by sorting."""
    valid = np.flatnonzero(finite)
    keys = np.floor((points[valid] - corner) / resolution).astype(np.int64) + 1
    unique, inverse = np.unique(cell_numbers(keys, dims), return_inverse=True)
    count = len(unique)
    # The 26-neighbourhood plus the voxel itself, as OctreePointCloudAdjacency::computeNeighbors finds it.
    offsets = np.array([(dx * dims[1] + dy) * dims[2] + dz
                        for dx in (-1, 0, 1) for dy in (-1, 0, 1) for dz in (-1, 0, 1)])
    targets = unique[:, None] + offsets[None, :]
    position = np.searchsorted(unique, targets).clip(max=count - 1)
    found = unique[position] == targets
    # Row-major order of ``found`` lists each voxel's neighbours in increasing index: the CSR arrays directly.
    indptr = np.concatenate([[0], np.cumsum(found.sum(axis=1))])
    adjacency = sparse.csr_matrix((np.ones(int(indptr[-1])), position[found], indptr), shape=(count, count))
    weights = np.bincount(inverse, minlength=count).astype(float)
    sums = np.stack([np.bincount(inverse, points[valid, axis], minlength=count) for axis in range(3)], axis=1)
    color_sums = np.stack([np.bincount(inverse, colors[valid, axis], minlength=count) for axis in range(3)], axis=1)
    voxel_of_point = np.full(len(points), -1)
    voxel_of_point[valid] = inverse
    return voxel_of_point, unique, sums / weights[:, None], color_sums / weights[:, None], adjacency


def _voxel_normals(centroids, adjacency):
    """Unit normal of each voxel from PCL's weighted two-ring neighbourhood, flipped towards the origin."""
    # Sparse products give every voxel's weighted sums at once (W @ Y = Y + A @ Y + A @ (A @ Y), without forming
    # A @ A); no library computes this multiset covariance.
    shifted = centroids - centroids.mean(axis=0)  # centred, for a well-conditioned covariance
    outer = (shifted[:, :, None] * shifted[:, None, :]).reshape(-1, 9)
    columns = np.hstack([np.ones((len(shifted), 1)), shifted, outer])
    once = adjacency @ columns
    sums = columns + once + adjacency @ once
    total = sums[:, 0]
    mean = sums[:, 1:4] / total[:, None]
    covariance = (sums[:, 4:] / total[:, None]).reshape(-1, 3, 3) - mean[:, :, None] * mean[:, None, :]
    normals, values = supervoxel_loops.smallest_eigenvectors(np.ascontiguousarray(covariance))
    # A neighbourhood on one line (or one point) has no plane: PCL's eigen33 then divides zero by zero and the
    # normal is NaN (checked against PCL 1.13), so no supervoxel ever claims the voxel (NaN distances compare
    # false) and LCCP never joins it. Real surfaces give ratios above 1e-3, lines below 1e-12.
    normals[values[:, 1] <= 1e-8 * values[:, 2]] = np.nan
    flip = np.einsum("ij,ij->i", normals, -centroids) < 0
    normals[flip] *= -1
    return np.ascontiguousarray(normals)


def _adjacency_octree_corner(low, high, resolution):
    """The lower corner of PCL's adjacency octree: the points' bounding box (``low``, ``high``) centred in a cube of
    2**depth voxels; CloudError if the cube would be wider than ``MAX_OCTREE_SIDE`` voxels."""
    epsilon = np.finfo(np.float32).eps
    # Not geometry.directions.voxels.check_grid: its bound (2 ** 62 voxels along one axis) lets through clouds whose cube
    # numbers overflow (a point 1e12 m away).
    if not ((high - low) / resolution).max() <= MAX_OCTREE_SIDE:
        raise CloudError(f"supervoxels: the cloud is {(high - low).max():.3g} m wide, too wide for voxels of "
                         f"{resolution:g} m (at most {MAX_OCTREE_SIDE} of them across)")
    keys = max(int(np.ceil((high - low - epsilon) / resolution).max()), 2)
    side = 2.0 ** int(np.ceil(np.log2(keys) - epsilon)) * resolution
    oversize = (side - (high - low)) / 2.0
    return np.where(oversize > epsilon, low - oversize, low)


def _seeds(centroids, morton_order, params):
    """Seed voxels in PCL's octree order: the voxel nearest each occupied seed cell's centre, filtered by density."""
    corner = supervoxel_loops.seed_octree_corner(centroids[morton_order], params.seed_resolution,
                                                 float(np.finfo(np.float32).eps))
    keys = np.floor((centroids - corner) / params.seed_resolution).astype(np.int64)
    _, first = np.unique(_morton(keys), return_index=True)  # the occupied cells, in depth-first order
    cells = keys[first]
    tree = cKDTree(centroids)
    _, nearest = tree.query(corner + (cells + 0.5) * params.seed_resolution)
    radius = 0.5 * params.seed_resolution
    min_points = 0.05 * radius * radius * np.pi / params.voxel_resolution**2
    dense = tree.query_ball_point(centroids[nearest], radius, return_length=True) > min_points
    seeds = nearest[dense]
    _, first = np.unique(seeds, return_index=True)  # a voxel nearest to two cells seeds one supervoxel
    return seeds[np.sort(first)]


def _morton(cells):
    """Depth-first octree order of integer cell keys (0 to 2**21 - 1; x the most significant bit of each level, as
    PCL's octree): the bits of each axis spread three apart by the usual masks (five steps an axis, not 63 of a
    bit-by-bit loop), x's above y's above z's."""
    code = np.zeros(len(cells), dtype=np.uint64)
    for axis in range(3):
        bits = cells[:, axis].astype(np.uint64) & np.uint64(0x1FFFFF)
        for shift, mask in ((32, 0x1F00000000FFFF), (16, 0x1F0000FF0000FF), (8, 0x100F00F00F00F00F),
                            (4, 0x10C30C30C30C30C3), (2, 0x1249249249249249)):
            bits = (bits | (bits << np.uint64(shift))) & np.uint64(mask)
        code |= bits << np.uint64(2 - axis)
    return code.astype(np.int64)


def _expand(centroids, normals, colors, adjacency, seeds, params):
    """Grow the supervoxels from ``seeds``; return the owner (seed index) of each voxel, -1 if unreached."""
    rounds = int(1.8 * params.seed_resolution / params.voxel_resolution) - 1
    single = np.float32
    return supervoxel_loops.expand(
        adjacency.indptr.astype(np.int64), adjacency.indices.astype(np.int32),
        *(np.ascontiguousarray(data, dtype=np.float32) for data in (centroids, normals, colors)),  # PCL's floats
        np.asarray(seeds, dtype=np.int32), max(rounds, 0), single(params.seed_resolution),
        single(params.color_importance), single(params.spatial_importance), single(params.normal_importance))


def _supervoxel_adjacency(owner, adjacency):
    """Pairs (i < j) of supervoxels owning adjacent voxels (PCL's getSupervoxelAdjacency)."""
    sources, targets = adjacency.nonzero()
    a, b = owner[sources], owner[targets]
    keep = (a >= 0) & (b >= 0) & (a < b)  # the adjacency is symmetric: each pair once
    codes = np.unique(a[keep].astype(np.int64) * (owner.max() + 1) + b[keep])
    return np.column_stack([codes // (owner.max() + 1), codes % (owner.max() + 1)]).astype(int)
