"""The step after LCCP: the table split from the objects and feet given back (geometry.perception.tabletop); the
weak-link split has its own file, test_weak_links.py."""

import numpy as np
import pytest

from geometry.perception.lccp import lccp
from geometry.perception.pipeline import PerceptionParams, perceive, scene_graph, table_plane
from geometry.perception.supervoxels import supervoxels
from geometry.synthetic.raycast import Box, Cylinder, Sphere, known_scenes, render
from geometry.perception.tabletop import TabletopParams, _group_quantiles, split_table
from reasoner.errors import CloudError

PARAMS = PerceptionParams()


def _segmented(shapes):
    """A noise-free frame of ``shapes``, its supervoxels, LCCP segments, table plane and truth per voxel."""
    frame = render(shapes)
    points = frame.points_camera()
    sv = supervoxels(points)
    segments = lccp(sv, params=PARAMS.lccp)
    truth = np.full(len(sv.voxel_centroids), -1)
    valid = sv.voxel_of_point >= 0
    truth[sv.voxel_of_point[valid]] = frame.labels.reshape(-1)[valid]  # a voxel's last point's label: enough here
    return frame, sv, segments, table_plane(sv, PARAMS), truth


def _iou(a, b):
    return (a & b).sum() / (a | b).sum()


def test_an_object_lccp_joined_to_the_table_is_split_from_it():
    frame, sv, segments, plane, truth = _segmented([Box("box", (0.0, 0.0, 0.05), (0.14, 0.10, 0.10))])
    joined = np.zeros_like(segments)  # as if LCCP had joined the box to the table through one convex connection
    objects = split_table(sv, joined, plane, 0.0075)
    assert set(np.unique(objects[objects >= 0])) == {0, 1}
    assert _iou(objects == 1, truth == frame.names.index("box")) >= 0.9


def test_the_foot_along_the_table_is_merged_into_its_object():
    frame, sv, segments, plane, truth = _segmented(known_scenes()["stack"].shapes)
    voxel_segment = np.append(segments, -1)[sv.voxel_owner]
    base = truth == frame.names.index("base")
    low = plane.signed_distance(sv.voxel_centroids) < 0.02
    foot = np.bincount(voxel_segment[base & low & (voxel_segment >= 0)]).argmax()
    main = np.bincount(voxel_segment[base & ~low & (voxel_segment >= 0)]).argmax()
    assert foot != main  # LCCP's foot: the base's bottom strip is a segment of its own
    objects = split_table(sv, segments, plane, 0.0075)
    assert len(np.unique(objects[objects > 0])) == 2
    assert _iou(objects == np.bincount(objects[base & ~low]).argmax(), base) >= 0.9
    assert (objects[base & low] == objects[base & ~low][0]).mean() > 0.9


def test_without_the_foot_rule_the_foot_stays_an_object():
    frame, sv, segments, plane, truth = _segmented(known_scenes()["stack"].shapes)
    objects = split_table(sv, segments, plane, 0.0075, TabletopParams(foot_height=0.0))
    assert len(np.unique(objects[objects > 0])) == 3


def test_tabletop_parameters_are_checked():
    with pytest.raises(CloudError, match="table_angle"):
        TabletopParams(table_angle=120.0)
    with pytest.raises(CloudError, match="foot_height"):
        TabletopParams(foot_height=-0.01)
    with pytest.raises(CloudError, match="min_segment_size"):
        TabletopParams(min_segment_size=1.5)


#: A plate 2 cm high with a pedestal on it, and a board 2 cm high with a ball on it: thin objects under taller ones.
THIN_UNDER_TALL = (Cylinder("plate", (-0.15, 0.0, 0.01), 0.11, 0.02),
                   Cylinder("pedestal", (-0.15, 0.03, 0.07), 0.04, 0.10),
                   Box("board", (0.17, 0.0, 0.01), (0.22, 0.2, 0.02)),
                   Sphere("ball", (0.17, -0.03, 0.0575), 0.0375))


def _perceived(frame, params=PerceptionParams()):
    return perceive(frame.points_camera(), camera_pose=frame.camera.pose, labels=frame.labels.reshape(-1),
                    label_names=dict(enumerate(frame.names)), params=params)


@pytest.mark.parametrize("seed", [None, 0, 1])
def test_a_thin_object_with_a_flat_top_under_a_taller_one_is_no_foot(seed):
    frame = render(THIN_UNDER_TALL) if seed is None else render(THIN_UNDER_TALL, noise=0.002, seed=seed)
    result = _perceived(frame)
    assert sorted(result.ids) == ["ball", "board", "pedestal", "plate", "table"]
    touching, support = scene_graph(result)
    assert support == {"plate": "table", "pedestal": "plate", "board": "table", "ball": "board"}
    assert touching == {("plate", "table"), ("pedestal", "plate"), ("board", "table"), ("ball", "board")}
    # Without the flat-top rule the plate and the board, 2 cm thick, are taken for the feet of what stands on them.
    merged = _perceived(frame, PerceptionParams(table=TabletopParams(flat_top_fraction=1.0)))
    assert sorted(merged.ids) == ["board", "plate", "table"]


def test_the_flat_top_parameters_are_checked():
    with pytest.raises(CloudError, match="flat_top_fraction"):
        TabletopParams(flat_top_fraction=1.5)
    with pytest.raises(CloudError, match="flat_top_size"):
        TabletopParams(flat_top_size=2.5)
    with pytest.raises(CloudError, match="flat_top_size"):
        TabletopParams(flat_top_size=-1)


def test_one_groups_quantiles_are_the_order_statistics_the_sort_gives():
    # one group is taken by partition, several by one sort: the same picks (floor(q * (n - 1)) of the sorted values)
    rng = np.random.default_rng(3)
    values = rng.normal(size=101)
    for quantiles in ([0.5], [0.1, 0.9], [0.0, 1.0]):
        alone = _group_quantiles(np.zeros(101, dtype=int), values, 1, quantiles)
        among = _group_quantiles(np.r_[np.zeros(101, dtype=int), [1]], np.r_[values, 9.0], 2, quantiles)
        ranked = np.sort(values)
        for q, one, two in zip(quantiles, alone, among):
            assert one[0] == two[0] == ranked[int(np.floor(q * 100))]
    assert np.isnan(_group_quantiles(np.zeros(0, dtype=int), np.zeros(0), 1, [0.5])[0][0])
