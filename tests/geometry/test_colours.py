"""Objects told apart by colour after the geometry (geometry/perception/colours.py): two colours in one object are
two objects; a strip of a neighbour's colour goes to that neighbour, one of the table's colour near the plane to
the table; shading is no colour; stray points stay where they were; nothing is split with the colour step off."""

import numpy as np
import pytest

from geometry.perception.colours import ColourParams, split_by_colour
from geometry.perception.pipeline import PerceptionParams, perceive
from geometry.perception.table_plane import Plane
from geometry.synthetic.raycast import Box, render

TABLE = Plane((0.0, 0.0, 1.0), 0.0)  # z up, the table at z = 0
RED, GREEN, WOOD = (200.0, 40.0, 40.0), (40.0, 180.0, 60.0), (150.0, 110.0, 70.0)


def _block(rng, centre, size, count, colour, shade=(1.0, 1.0)):
    """``count`` points in a box around ``centre`` with ``colour`` scaled by a random shade in ``shade``."""
    points = rng.uniform(-0.5, 0.5, (count, 3)) * size + centre
    colours = np.outer(rng.uniform(*shade, count), colour) + rng.normal(0.0, 3.0, (count, 3))
    return points, np.clip(colours, 0, 255)


def _scene(*blocks):
    """The points, colours and groups of ``blocks`` ((points, colours, group) each), the table first."""
    points = np.concatenate([b[0] for b in blocks])
    colours = np.concatenate([b[1] for b in blocks])
    groups = np.concatenate([np.full(len(b[0]), b[2]) for b in blocks])
    return points, colours, groups


def _table(rng):
    return (*_block(rng, (0.0, 0.0, 0.0), (0.6, 0.6, 0.002), 4000, WOOD), 0)


def test_two_colours_in_one_object_are_two_objects_and_shading_is_none():
    rng = np.random.default_rng(0)
    red = _block(rng, (0.0, 0.0, 0.05), (0.1, 0.1, 0.1), 800, RED, shade=(0.5, 1.0))  # lit and shaded faces
    green = _block(rng, (0.1, 0.0, 0.05), (0.1, 0.1, 0.1), 600, GREEN, shade=(0.5, 1.0))
    points, colours, groups = _scene(_table(rng), (*red, 1), (*green, 1))
    result = split_by_colour(points, colours, groups, TABLE)
    assert set(np.unique(result[groups == 1])) == {1, 2}
    assert len(set(result[4000:4800])) == 1 and len(set(result[4800:])) == 1 and result[4000] != result[4800]
    assert np.array_equal(result[:4000], groups[:4000])
    shaded_only = _scene(_table(rng), (*red, 1))
    assert np.array_equal(split_by_colour(*shaded_only, TABLE), shaded_only[2])


def test_a_strip_of_a_neighbours_colour_goes_to_that_neighbour():
    rng = np.random.default_rng(1)
    red = _block(rng, (0.0, 0.0, 0.05), (0.1, 0.1, 0.1), 800, RED)
    strip = _block(rng, (0.056, 0.0, 0.05), (0.01, 0.1, 0.1), 120, GREEN)  # the green box's edge, taken by red
    green = _block(rng, (0.11, 0.0, 0.05), (0.1, 0.1, 0.1), 700, GREEN)
    points, colours, groups = _scene(_table(rng), (*red, 1), (*strip, 1), (*green, 2))
    result = split_by_colour(points, colours, groups, TABLE)
    assert set(result[4000:4800]) == {1} and set(result[4800:]) == {2}
    far = _scene(_table(rng), (*red, 1), (*_block(rng, (0.056, 0.0, 0.05), (0.01, 0.1, 0.1), 120, GREEN), 1),
                 (*_block(rng, (0.3, 0.0, 0.05), (0.1, 0.1, 0.1), 700, GREEN), 2))  # the green box 20 cm away
    assert set(split_by_colour(*far, TABLE)[4800:4920]) == {3}  # no neighbour of its colour: an object of its own


def test_a_strip_of_the_tables_colour_along_the_base_goes_to_the_table():
    rng = np.random.default_rng(4)
    red = _block(rng, (0.0, 0.0, 0.05), (0.1, 0.1, 0.1), 800, RED)
    foot = _block(rng, (0.0, -0.055, 0.004), (0.1, 0.01, 0.006), 150, WOOD)  # the table's strip along its base
    points, colours, groups = _scene(_table(rng), (*red, 1), (*foot, 1))
    result = split_by_colour(points, colours, groups, TABLE)
    assert set(result[4000:4800]) == {1} and set(result[4800:]) == {0}
    raised = points.copy()
    raised[4800:, 2] += 0.05  # the same colour 5 cm up is no table: an object of its own
    assert set(split_by_colour(raised, colours, groups, TABLE)[4800:]) == {2}


def test_stray_points_of_another_colour_stay_with_their_object():
    rng = np.random.default_rng(2)
    red = _block(rng, (0.0, 0.0, 0.05), (0.1, 0.1, 0.1), 800, RED)
    strip = _block(rng, (0.056, 0.0, 0.05), (0.01, 0.1, 0.1), 120, GREEN)
    green = _block(rng, (0.11, 0.0, 0.05), (0.1, 0.1, 0.1), 700, GREEN)
    stray = (np.array([[0.056, 0.0, 0.05], [0.055, 0.01, 0.04]]), np.array([[40.0, 40.0, 200.0]] * 2))  # blue
    points, colours, groups = _scene(_table(rng), (*red, 1), (*strip, 1), (*stray, 1), (*green, 2))
    result = split_by_colour(points, colours, groups, TABLE)
    assert set(result[4920:4922]) == {1} and set(result[4800:4920]) == {2}


@pytest.mark.parametrize("colour", [ColourParams(), None])
def test_perceive_splits_two_touching_boxes_of_two_colours_only_with_the_colour_step(colour):
    """Two boxes of one height pressed together front to front: their tops continue each other, LCCP joins them,
    and only their colours tell them apart."""
    boxes = [Box("red", (-0.05, 0.0, 0.05), (0.1, 0.1, 0.1)), Box("green", (0.05, 0.0, 0.05), (0.1, 0.1, 0.1))]
    frame = render(boxes, noise=0.002, seed=3)
    names = np.asarray(frame.names)
    label = frame.labels.reshape(-1)
    colours = np.zeros((len(label), 3))
    colours[label == 0] = WOOD
    colours[label == list(names).index("red")] = RED
    colours[label == list(names).index("green")] = GREEN
    result = perceive(frame.points_camera(), colours, frame.camera.pose, label, dict(enumerate(frame.names)),
                      params=PerceptionParams(colour=colour))
    found = {obj.id for obj in result.scene.objects} - {"table", "hand"}
    if colour is None:
        assert len(found) == 1  # LCCP's one segment
    else:
        assert found == {"red", "green"} and ("green", "red") in result.scene.touching
