"""Where a held object is put down (geometry/directions/place.py): on a large top, the free spot nearest to the
object, clear of what stands there; on a small one, the middle of its top, as the paper has it, if that is clear."""

from __future__ import annotations

from types import SimpleNamespace

import numpy as np

from geometry.directions import ground_primitives
from geometry.directions.place import LARGE_TOP, place_spot
from geometry.synthetic.surfaces import box_surface, cylinder_surface, sphere_surface

UP = np.array([0.0, 0.0, 1.0])
CLEARANCE = 0.05


def _kitchen():
    """A 1.2 x 0.8 m table (top at z = 0), a 30 x 20 cm board on it at (0.2, 0.1) and an orange on the board."""
    return {"table": box_surface((1.2, 0.8, 0.05), (0, 0, -0.025), 60000, 0),
            "board": box_surface((0.3, 0.2, 0.02), (0.2, 0.1, 0.01), 8000, 1),
            "orange": sphere_surface(0.0375, (0.25, 0.12, 0.0575), 2000, 2)}


def test_the_spot_on_a_table_is_beside_the_board_nearest_to_the_orange_and_clear_of_it():
    clouds = _kitchen()
    spot = place_spot(clouds, "table", "orange", UP, CLEARANCE)
    assert spot is not None and abs(spot[2]) < 1e-6  # on the table's top face
    radius = 0.0375
    gap_x = max(0.05 - spot[0], spot[0] - 0.35, 0)  # from the board's footprint, x 0.05..0.35, y 0..0.2
    gap_y = max(0.0 - spot[1], spot[1] - 0.2, 0)
    assert np.hypot(gap_x, gap_y) >= radius + CLEARANCE - 0.01  # the footprint keeps the hand's clearance
    assert np.hypot(gap_x, gap_y) <= radius + CLEARANCE + 0.02  # and is as near to the board as that allows
    # nearer to the orange than the table's middle is, and within the table less half the orange's footprint
    assert np.hypot(*(spot[:2] - [0.25, 0.12])) < np.hypot(0.25, 0.12)
    assert abs(spot[0]) <= 0.6 - 0.5 * radius + 0.01 and abs(spot[1]) <= 0.4 - 0.5 * radius + 0.01


def test_a_top_with_no_free_spot_has_none():
    clouds = _kitchen()
    clouds["crowd"] = box_surface((1.2, 0.8, 0.1), (0, 0, 0.05), 60000, 3)  # something covering the whole table
    assert place_spot(clouds, "table", "orange", UP, CLEARANCE) is None


def test_on_a_small_top_the_spot_is_its_middle_while_nothing_stands_near_it():
    plate = {"plate": cylinder_surface(0.11, 0.02, (0.1, 0.2, 0.01), 4000, 4),
             "orange": sphere_surface(0.0375, (0.4, 0.2, 0.0375), 2000, 2)}
    assert 0.22 < LARGE_TOP * 2 * 0.0375  # a plate 22 cm across is small for an orange
    spot = place_spot(plate, "plate", "orange", UP, CLEARANCE)
    assert np.allclose(spot[:2], [0.1, 0.2], atol=0.005) and abs(spot[2] - 0.02) < 0.002  # the middle of its top
    plate["cup"] = cylinder_surface(0.03, 0.08, (0.15, 0.2, 0.06), 2000, 5)  # a cup on the plate, 5 cm from it
    assert place_spot(plate, "plate", "orange", UP, CLEARANCE) is None  # within the footprint and the hand's radius


def test_a_place_above_the_table_is_grounded_at_the_spot_and_other_moves_at_the_centroid():
    clouds = _kitchen()
    transform = SimpleNamespace(name="above", direction="up", offset=0.1)
    steps = [SimpleNamespace(index=1, text="move(orange, T[lift])", name="move", object="orange", role="main",
                             transform=SimpleNamespace(name="lift", direction="up", offset=0.1)),
             SimpleNamespace(index=2, text="move(table, T[above])", name="move", object="table", role="secondary",
                             transform=transform)]
    lift, place = ground_primitives(steps, clouds)
    assert np.allclose(lift.position, clouds["orange"].mean(axis=0))
    assert np.allclose(place.position, place_spot(clouds, "table", "orange", UP, CLEARANCE))
    assert np.allclose(place.target, np.array(place.position) + [0, 0, 0.1])


def test_a_huge_top_is_searched_on_a_bounded_grid():
    clouds = {"floor": box_surface((200.0, 200.0, 0.1), (0, 0, -0.05), 200000, 0),
              "orange": sphere_surface(0.0375, (1.0, 1.0, 0.0375), 2000, 2)}
    spot = place_spot(clouds, "floor", "orange", UP, CLEARANCE)
    assert spot is not None and np.hypot(*(spot[:2] - [1.0, 1.0])) < 1.0  # near the orange, found on a coarse grid
