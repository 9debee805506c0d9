"""LCCP's connection tests (convexity, concavity tolerance, sanity, extended convexity) and small-segment merging."""

import numpy as np
import pytest

from geometry.perception.lccp import (LCCPParams, _merge_small_segments, convex_connections, lccp, merged_adjacency,
                                     segment_adjacency)
from geometry.perception.supervoxels import Supervoxels
from reasoner.errors import CloudError


def _two_patches(angle_deg: float, convex: bool, along: float = 0.0) -> Supervoxels:
    """Two supervoxels 3 cm apart at 1 m from the camera, each tilted by ``angle_deg`` / 2 (camera frame).

    A ridge towards the camera is convex; a valley is concave. ``along`` shifts the second patch along the edge."""
    half = np.radians(angle_deg) / 2
    sign = 1.0 if convex else -1.0
    left = np.array([-sign * np.sin(half), 0.0, -np.cos(half)])
    right = np.array([sign * np.sin(half), 0.0, -np.cos(half)])
    centroids = np.array([[-0.015, 0.0, 1.0], [0.015, along, 1.0]])
    empty = np.zeros((0, 3))
    return Supervoxels(voxel_of_point=np.zeros(0, dtype=int), voxel_centroids=empty, voxel_normals=empty,
                       voxel_colors=empty, voxel_owner=np.zeros(0, dtype=int), centroids=centroids,
                       normals=np.array([left, right]), colors=np.zeros((2, 3)), pcl_labels=np.array([1, 2]),
                       adjacency=np.array([[0, 1]]))


def _joined(sv, **params) -> bool:
    segments = lccp(sv, 0.0075, 0.03, LCCPParams(use_smoothness_check=False, **params))
    return bool(segments[0] == segments[1])


def test_convex_ridge_is_joined_and_concave_valley_is_cut():
    assert _joined(_two_patches(60, convex=True))
    assert not _joined(_two_patches(60, convex=False))


def test_concave_connection_within_the_tolerance_is_joined():
    assert _joined(_two_patches(8, convex=False))  # 8 degrees < concavity_tolerance_threshold = 10
    assert not _joined(_two_patches(8, convex=False), concavity_tolerance_threshold=5)
    assert not _joined(_two_patches(60, convex=True), concavity_tolerance_threshold=-1)  # below 0: nothing joins


def test_sanity_criterion_rejects_patches_meeting_along_their_edge():
    sideways = _two_patches(60, convex=True, along=0.2)  # the centroids lie nearly along n1 x n2
    assert _joined(sideways)
    assert not _joined(sideways, use_sanity_criterion=True)
    assert _joined(_two_patches(60, convex=True), use_sanity_criterion=True)


def test_smoothness_check_rejects_a_step_between_parallel_patches():
    sv = _two_patches(0, convex=True)
    step = Supervoxels(**{**sv.__dict__, "centroids": np.array([[-0.015, 0.0, 1.0], [0.015, 0.0, 1.01]])})
    assert convex_connections(sv, 0.0075, 0.03, LCCPParams()).all()
    assert not convex_connections(step, 0.0075, 0.03, LCCPParams()).any()  # 1 cm > 0.1 * 0.0075 m


def test_extended_convexity_needs_a_common_convex_neighbour():
    sv = _two_patches(60, convex=True)
    assert _joined(sv)
    assert not _joined(sv, use_extended_convexity=True)


def test_small_segments_merge_into_their_largest_neighbour():
    segments = np.array([0, 0, 0, 1, 2, 2])
    edges = np.array([[0, 1], [1, 2], [2, 3], [3, 4], [4, 5]])
    merged = _merge_small_segments(segments, edges, min_size=1)
    assert (merged == np.array([0, 0, 0, 0, 2, 2])).all()
    isolated = _merge_small_segments(np.array([0, 0, 1]), np.array([[0, 1]]), min_size=1)
    assert (isolated == [0, 0, 1]).all()  # a segment with no neighbour stays


def test_bad_parameters_are_cloud_errors():
    with pytest.raises(CloudError, match="min_segment_size"):
        LCCPParams(min_segment_size=-1)
    with pytest.raises(CloudError, match="concavity"):
        LCCPParams(concavity_tolerance_threshold=float("nan"))


def test_the_adjacency_after_a_merge_is_the_adjacency_of_the_merged_segments():
    rng = np.random.default_rng(5)
    segments = rng.integers(0, 12, size=300)
    edges = rng.integers(0, 300, size=(900, 2))
    pairs, shared = segment_adjacency(segments, edges)
    for label, into in ((3, 7), (7, 0), (11, 2), (2, 5)):
        segments = np.where(segments == label, into, segments)
        pairs, shared = merged_adjacency(pairs, shared, label, into)
        expected_pairs, expected_shared = segment_adjacency(segments, edges)
        assert pairs.tolist() == expected_pairs.tolist() and shared.tolist() == expected_shared.tolist()
