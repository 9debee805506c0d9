"""VCCS supervoxels: PCL's voxel grid, normals towards the camera, seed-sized clusters, adjacency."""

import re

import numpy as np
import pytest

from geometry.perception.supervoxels import SupervoxelParams, _morton, supervoxels
from reasoner.errors import CloudError


def _plane(size=0.3, depth=1.0, spacing=0.002, tilt=0.0):
    """A square patch facing the camera (camera frame, metres), tilted by ``tilt`` radians about the x axis."""
    u, v = np.meshgrid(np.arange(-size / 2, size / 2, spacing), np.arange(-size / 2, size / 2, spacing))
    points = np.column_stack([u.ravel(), v.ravel() * np.cos(tilt), depth + v.ravel() * np.sin(tilt)])
    return points


def test_normals_point_towards_the_camera():
    sv = supervoxels(np.vstack([_plane(tilt=0.6), _plane(depth=1.2, tilt=-0.6)]))
    finite = np.isfinite(sv.normals).all(axis=1)
    assert finite.all()
    assert (np.einsum("ij,ij->i", sv.normals, -sv.centroids) > 0).all()


def test_a_plane_gives_seed_sized_supervoxels_with_the_plane_normal():
    sv = supervoxels(_plane())
    expected = (0.3 / 0.03) ** 2
    assert 0.5 * expected <= len(sv) <= 2 * expected
    assert np.allclose(np.abs(sv.normals[:, 2]), 1.0, atol=1e-6)


def test_adjacency_pairs_are_unique_ordered_and_touch():
    sv = supervoxels(_plane())
    pairs = sv.adjacency
    assert (pairs[:, 0] < pairs[:, 1]).all()
    assert len(np.unique(pairs, axis=0)) == len(pairs)
    gaps = np.linalg.norm(sv.centroids[pairs[:, 0]] - sv.centroids[pairs[:, 1]], axis=1)
    assert gaps.max() < 3 * 0.03  # neighbours lie within a few seed cells of each other


def test_non_finite_points_get_no_voxel_and_results_are_deterministic():
    points = _plane()
    points[::7] = np.nan
    first, second = supervoxels(points), supervoxels(points)
    assert (first.voxel_of_point[::7] == -1).all()
    assert (first.point_labels[::7] == -1).all()
    assert np.array_equal(first.point_labels, second.point_labels)


def test_voxel_resolution_sets_the_voxel_count():
    coarse = supervoxels(_plane(), params=SupervoxelParams(voxel_resolution=0.015))
    fine = supervoxels(_plane())
    assert 3 < len(fine.voxel_centroids) / len(coarse.voxel_centroids) < 5  # 4 for a plane at half the size


@pytest.mark.parametrize("field, value", [("voxel_resolution", 0.0), ("seed_resolution", -1.0),
                                          ("normal_importance", float("nan")), ("seed_resolution", 0.001)])
def test_bad_parameters_are_cloud_errors(field, value):
    with pytest.raises(CloudError, match="supervoxels"):
        SupervoxelParams(**{field: value})


def test_all_nan_cloud_is_a_cloud_error():
    with pytest.raises(CloudError, match="no finite point"):
        supervoxels(np.full((10, 3), np.nan))


@pytest.mark.parametrize("far", [1e300, 1e12, 1e5])
def test_a_cloud_wider_than_the_octree_is_a_cloud_error(far):
    points = np.vstack([_plane(), [[far, 0.0, 1.0]]])
    with pytest.raises(CloudError, match=re.escape(f"supervoxels: the cloud is {far:.3g} m wide, too wide for voxels")):
        supervoxels(points)


def test_a_cloud_within_the_octree_is_clustered():
    sv = supervoxels(np.vstack([_plane(), [[7000.0, 0.0, 1.0]]]))  # 2 ** 20 voxels of 7.5 mm are 7.9 km
    plane = sv.point_labels[:-1]
    assert (plane >= 0).all() and sv.point_labels[-1] not in plane  # the far point is a supervoxel of its own
    assert 0.5 * (0.3 / 0.03) ** 2 <= len(np.unique(plane)) <= 2 * (0.3 / 0.03) ** 2


def _pcl_expand(indptr, indices, xyz, normals, rgb, seeds, rounds, params):
    """PCL 1.13's expandSupervoxels transcribed as it is written (SupervoxelHelper::expand with its set of leaves,
    removeLeaf and the new_owned buffer; updateCentroid; empty helpers erased), in plain Python: the reference."""
    f = np.float32
    owner = {}
    distance = np.full(len(xyz), np.finfo(np.float32).max, dtype=np.float32)
    leaves = [set() for _ in seeds]
    for helper, seed in enumerate(seeds):
        leaves[helper].add(int(seed))
        owner[int(seed)] = helper
    centroid = [np.zeros(9, dtype=np.float32) for _ in seeds]
    helpers = list(range(len(seeds)))
    for _ in range(rounds):
        for helper in helpers:
            new_owned = []
            c = centroid[helper]
            for leaf in sorted(leaves[helper]):
                for voxel in indices[indptr[leaf]:indptr[leaf + 1]]:
                    voxel = int(voxel)
                    if owner.get(voxel) == helper:
                        continue
                    spatial = f(np.sqrt(np.sum((c[:3] - xyz[voxel]) ** 2))) / f(params.seed_resolution)
                    color = f(np.sqrt(np.sum((c[3:6] - rgb[voxel]) ** 2))) / f(255.0)
                    cosine = f(1.0) - abs(f(np.dot(c[6:], normals[voxel])))
                    dist = (cosine * f(params.normal_importance) + color * f(params.color_importance)
                            + spatial * f(params.spatial_importance))
                    if dist < distance[voxel]:
                        distance[voxel] = dist
                        if voxel in owner:
                            leaves[owner[voxel]].discard(voxel)
                        owner[voxel] = helper
                        new_owned.append(voxel)
            leaves[helper].update(new_owned)
        helpers = [helper for helper in helpers if leaves[helper]]
        for helper in helpers:
            members = sorted(leaves[helper])
            mean = np.mean(np.asarray(xyz, dtype=float)[members], axis=0)
            colour = np.mean(np.asarray(rgb, dtype=float)[members], axis=0)
            normal = np.sum(np.asarray(normals, dtype=float)[members], axis=0)
            length = np.linalg.norm(normal)
            centroid[helper] = np.concatenate([mean, colour, normal / length if length > 0 else normal]).astype(
                np.float32)
    found = np.full(len(xyz), -1)
    for voxel, helper in owner.items():
        found[voxel] = helper
    return found


@pytest.mark.parametrize("seed", range(4))
def test_the_expansion_is_pcls_own_order_exactly(seed):
    """The compiled expansion against PCL's code transcribed as written, on rough random surfaces: a supervoxel
    expands only from the voxels it still holds at its turn (not from one an earlier supervoxel took and it takes
    back in the same turn), so the two agree voxel for voxel."""
    from geometry.perception import supervoxel_loops
    from geometry.perception.supervoxels import _expand, _seeds, _voxel_normals, _voxelise

    rng = np.random.default_rng(seed)
    u, v = rng.uniform(-0.12, 0.12, (2, 6000))
    points = np.column_stack([u, v, 1.0 + 0.04 * np.sin(9 * u) * np.cos(7 * v) + rng.normal(0, 0.002, len(u))])
    params = SupervoxelParams(seed_resolution=0.02)
    finite = np.ones(len(points), dtype=bool)
    _, centroids, colors, adjacency, morton_order = _voxelise(points, np.zeros_like(points), finite,
                                                              params.voxel_resolution)
    normals = _voxel_normals(centroids, adjacency)
    seeds = _seeds(centroids, morton_order, params)
    rounds = int(1.8 * params.seed_resolution / params.voxel_resolution) - 1
    data = [np.asarray(a, dtype=np.float32) for a in (centroids, normals, colors)]
    expected = _pcl_expand(adjacency.indptr, adjacency.indices, *data, seeds, rounds, params)
    assert len(seeds) > 20 and (expected >= 0).mean() > 0.9
    assert np.array_equal(_expand(centroids, normals, colors, adjacency, seeds, params), expected)
    assert supervoxel_loops.FLOAT_MAX == np.finfo(np.float32).max


def test_the_closed_form_normals_are_the_smallest_eigenvectors():
    """PCL's eigen33 in closed form against LAPACK (numpy's eigh) on random covariances, and NaN for a line."""
    from geometry.perception.supervoxel_loops import smallest_eigenvectors

    rng = np.random.default_rng(3)
    spread = rng.normal(size=(500, 3, 3)) * np.array([1.0, 0.5, 0.01])  # flat neighbourhoods, as surfaces give
    covariances = np.einsum("nij,nkj->nik", spread, spread)
    vectors, values = smallest_eigenvectors(covariances)
    expected_values, expected_vectors = np.linalg.eigh(covariances)
    assert np.allclose(values, expected_values, rtol=1e-6, atol=1e-12)
    assert np.allclose(np.abs(np.einsum("ni,ni->n", vectors, expected_vectors[:, :, 0])), 1.0, atol=1e-9)
    line = np.outer([1.0, 2.0, 0.5], [1.0, 2.0, 0.5])[None]
    assert np.isnan(smallest_eigenvectors(line)[0]).all()


def test_the_morton_code_orders_cells_as_the_octree_walks_them():
    # the definition: level by level from the top bit, x's bit above y's above z's (PCL's octree child order)
    cells = np.random.default_rng(0).integers(0, 2**21, size=(5000, 3))
    cells[:3] = [[0, 0, 0], [2**21 - 1] * 3, [1, 0, 0]]
    expected = np.zeros(len(cells), dtype=np.int64)
    for bit in range(20, -1, -1):
        for axis in range(3):
            expected = (expected << 1) | ((cells[:, axis] >> bit) & 1)
    assert (_morton(cells) == expected).all()
    assert _morton(np.array([[1, 0, 0], [0, 1, 0], [0, 0, 1]])).tolist() == [4, 2, 1]
