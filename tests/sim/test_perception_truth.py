"""Scoring perception against the simulator's truth (sim/perception_truth.py), and the generalisation benchmark's
seeded small version: random layouts rendered, perceived and scored, one view and two views fused."""

from __future__ import annotations

import importlib.util
from pathlib import Path

import numpy as np
import pytest

from geometry.perception.pipeline import PerceptionParams, perceive
from sim.perception_truth import (GOOD_IOU, graph_failures, object_ious, part_failures, score_frame, score_views,
                                  view_around, voxel_keys)

NAMES = ("table", "box", "can")


def _cubes():
    """Points of two 3 cm cubes 10 cm apart, labelled 1 and 2, and a table patch labelled 0 (world frame, metres)."""
    grid = np.stack(np.meshgrid(*[np.arange(0, 0.03, 0.0025)] * 3), -1).reshape(-1, 3)
    table = np.column_stack([np.random.default_rng(0).uniform(-0.2, 0.2, (500, 2)), np.full(500, -0.001)])
    points = np.vstack([table, grid, grid + (0.1, 0, 0)])
    labels = np.repeat([0, 1, 2], [len(table), len(grid), len(grid)])
    return points, labels


def test_a_perfect_perception_has_iou_one_and_no_part_failure():
    points, labels = _cubes()
    assert object_ious(points, labels, NAMES, labels, NAMES) == {"box": 1.0, "can": 1.0}
    assert part_failures(labels, NAMES, labels, NAMES) == []


def test_two_objects_in_one_segment_are_a_merge_and_the_lost_one_has_iou_zero():
    points, labels = _cubes()
    perceived = np.where(labels == 2, 1, labels)  # the can's points perceived as the box
    iou = object_ious(points, labels, NAMES, perceived, ("table", "box"))
    assert iou["can"] == 0.0 and 0.4 < iou["box"] < 0.6
    assert part_failures(labels, NAMES, perceived, ("table", "box")) == [("merged", "box + can")]


def test_one_object_in_two_segments_is_a_split():
    points, labels = _cubes()
    perceived = labels.copy()
    box = np.flatnonzero(labels == 1)
    perceived[box[points[box, 2] > 0.015]] = 3  # the box's upper half a segment of its own
    ids = ("table", "box", "can", "box_2")
    assert part_failures(labels, NAMES, perceived, ids) == [("split", "box into box, box_2")]
    assert object_ious(points, labels, NAMES, perceived, ids)["box"] < GOOD_IOU


def test_graph_failures_name_missed_and_invented_pairs_and_wrong_supports():
    failures = graph_failures({("box", "table"), ("box", "can")}, {("box", "table"), ("can", "table")},
                              {"box": "table", "can": "box"}, {"box": "table", "can": "table"})
    assert failures == [("touching missed", "box-can"), ("touching invented", "can-table"),
                        ("wrong support", "can on table (is on box)")]


def test_voxel_keys_ignore_missing_points():
    assert voxel_keys(np.array([[0.001, 0.001, 0.001], [np.nan, 0, 0]])) == {(0, 0, 0)}


def test_a_view_around_a_target_is_at_its_distance_and_elevation():
    view = view_around((0.0, 0.0, 0.05), 1.2, 45.0, 180.0)
    offset = np.subtract(view.position, view.target)
    assert np.isclose(np.linalg.norm(offset), 1.2) and np.isclose(np.degrees(np.arcsin(offset[2] / 1.2)), 45.0)
    assert offset[0] < 0 and abs(offset[1]) < 1e-9  # azimuth 180: from -x, the robot's side


@pytest.fixture(scope="module")
def bench():
    """The generalisation benchmark's module (benchmarks/bench_perception_generalisation.py)."""
    path = Path(__file__).resolve().parents[2] / "benchmarks" / "bench_perception_generalisation.py"
    spec = importlib.util.spec_from_file_location("bench_generalisation", path)
    module = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(module)
    return module


def test_the_benchmarks_seeded_small_version_scores_every_frame_and_is_deterministic(bench):
    layout, truth, shots = bench.frames(0, 1)
    first = score_frame("a", truth, shots[0], bench.perceived(shots[0]))
    _, truth_again, shots_again = bench.frames(0, 1)
    again = score_frame("a", truth_again, shots_again[0], bench.perceived(shots_again[0]))
    assert first == again  # seeded: the same layout, view, noise and perception
    assert set(first.iou) == {obj.id for obj in layout.scene.objects}
    assert first.true_touching == {tuple(sorted(pair)) for pair in layout.touching}  # the truth is the intended graph


def test_two_views_recover_the_contact_one_view_misses_in_a_seeded_layout(bench):
    # Layout 13 from two robot-like views: the first view misses that box_1 touches box_2, the second sees it.
    _, truth, shots = bench.frames(13, 2)
    fusion = bench.fused(shots)
    views = [score_frame(f"view {i}", truth, frame, fusion.views[i]) for i, frame in enumerate(shots)]
    fused = score_views("fused", truth, shots, fusion)
    assert ("box_1", "box_2") in views[0].true_touching - views[0].perceived_touching
    assert ("box_1", "box_2") in views[1].perceived_touching
    assert ("fused: box_1-box_2", True, True) in bench.hidden_contacts(views, fused)
    assert fused.perceived_touching == fused.true_touching


def test_two_views_join_the_pieces_of_an_object_one_view_splits_in_a_seeded_layout(bench):
    # Layout 68 from two robot-like views: the second view splits cylinder_1 into two pieces, one on the other; the
    # first sees it whole. Fused (a tie on the count, broken by the crease test), it is one object on its tray.
    # (Layout 15 served here until the supervoxels followed PCL's expansion order exactly: its split went away.)
    _, truth, shots = bench.frames(68, 2)
    fusion = bench.fused(shots)
    views = [score_frame(f"view {i}", truth, frame, fusion.views[i]) for i, frame in enumerate(shots)]
    fused = score_views("fused", truth, shots, fusion)
    assert views[1].perceived_support["cylinder_1_2"] == "cylinder_1"
    assert "cylinder_1_2" not in views[0].perceived_support
    assert "cylinder_1_2" not in fusion.ids and fused.perceived_support["cylinder_1"] == "tray_1"


def test_colour_tells_apart_a_box_and_a_cylinder_that_lccp_joins_in_a_seeded_layout(bench):
    # Layout 0 from its first robot-like view: cylinder_1 stands against box_1, and LCCP joins them in one segment
    # (named box_1 by its majority: cylinder_1 is lost); their colours differ, and the colour step
    # (geometry/perception/colours.py) gives each its own object.
    _, truth, shots = bench.frames(0, 1)
    view = bench.view_of(shots[0])
    scores = {}
    for name, params in (("geometry only", PerceptionParams(colour=None)), ("with colour", PerceptionParams())):
        perception = perceive(view.points, view.colors, view.pose, view.labels, view.label_names, params=params)
        scores[name] = score_frame(name, truth, shots[0], perception)
    assert scores["geometry only"].iou["cylinder_1"] < 0.8
    assert ("box_1", "cylinder_1") not in scores["geometry only"].perceived_touching
    assert scores["with colour"].iou["box_1"] >= 0.8 and scores["with colour"].iou["cylinder_1"] >= 0.8
    assert ("box_1", "cylinder_1") in scores["with colour"].perceived_touching
