"""Touching (cloud distance, plane distance along gravity for the table) and support."""

import numpy as np
import pytest
from scipy.spatial import cKDTree

from geometry.perception.contacts import contacts, default_touch_distance
from geometry.perception.table_plane import Plane
from geometry.synthetic.surfaces import box_surface, sphere_surface
from reasoner.errors import CloudError

UP = np.array([0.0, 0.0, 1.0])
TABLE = Plane((0.0, 0.0, 1.0), 0.0)  # z = 0, world frame


def _table_cloud():
    u, v = np.meshgrid(np.linspace(-0.5, 0.5, 100), np.linspace(-0.5, 0.5, 100))
    return np.column_stack([u.ravel(), v.ravel(), np.zeros(u.size)])


def test_default_touch_distance_is_a_voxel_plus_three_noise_deviations():
    assert default_touch_distance() == pytest.approx(0.0075 + 3 * 0.002)


def test_clouds_within_the_threshold_touch_and_farther_ones_do_not():
    a = box_surface((0.1, 0.1, 0.1), (0.0, 0.0, 0.05))
    near = box_surface((0.1, 0.1, 0.1), (0.105, 0.0, 0.05), seed=1)  # 5 mm gap
    far = box_surface((0.1, 0.1, 0.1), (-0.13, 0.0, 0.05), seed=2)  # 3 cm gap
    result = contacts({"a": a, "near": near, "far": far}, UP)
    assert result.touching == (("a", "near"),)
    assert contacts({"a": a, "near": near}, UP, touch_distance=0.002).touching == ()


def test_a_sphere_seen_from_above_touches_the_table_through_the_plane_test():
    sphere = sphere_surface(0.05, (0.0, 0.0, 0.05))
    visible = sphere[sphere[:, 2] > 0.02]  # the camera does not see the bottom: a 2 cm gap to the table points
    clouds = {"ball": visible, "table": _table_cloud()}
    gap, _ = cKDTree(clouds["table"]).query(visible)
    assert gap.min() > default_touch_distance()  # point distances alone would miss this contact
    result = contacts(clouds, UP, table="table", plane=TABLE)
    assert result.touching == (("ball", "table"),)
    assert result.support == {"ball": "table"}
    lifted = {"ball": visible + [0, 0, 0.05], "table": clouds["table"]}  # its lowest visible point 7 cm up
    assert contacts(lifted, UP, table="table", plane=TABLE).support == {"ball": "table"}  # nothing floats
    assert contacts({"ball": lifted["ball"]}, UP).support == {}  # alone, with no table: nothing to rest on


def test_support_is_the_touching_object_below_and_side_by_side_is_not_support():
    base = box_surface((0.2, 0.2, 0.1), (0.0, 0.0, 0.05))
    top = box_surface((0.1, 0.1, 0.1), (0.0, 0.0, 0.15), seed=1)
    side = box_surface((0.1, 0.1, 0.1), (0.15, 0.0, 0.05), seed=2)  # touches base's side, on the table
    clouds = {"base": base[base[:, 0] < 0.099], "top": top, "side": side, "table": _table_cloud()}
    result = contacts(clouds, UP, table="table", plane=TABLE)
    assert result.support == {"base": "table", "top": "base", "side": "table"}
    assert ("base", "side") in result.touching and ("base", "top") in result.touching


def test_gravity_other_than_the_plane_normal_measures_along_gravity():
    tilted_up = np.array([0.0, np.sin(0.3), np.cos(0.3)])
    sphere = sphere_surface(0.05, (0.0, 0.0, 0.05))
    clouds = {"ball": sphere[sphere[:, 2] > 0.02], "table": _table_cloud()}
    assert contacts(clouds, tilted_up, table="table", plane=TABLE).support == {"ball": "table"}


def test_bad_arguments_are_cloud_errors():
    with pytest.raises(CloudError, match="non-negative"):
        contacts({"a": np.zeros((3, 3))}, UP, touch_distance=-1)
    with pytest.raises(CloudError, match="up"):
        contacts({"a": np.zeros((3, 3))}, np.zeros(3))
    with pytest.raises(CloudError, match="plane"):
        contacts({"a": np.zeros((3, 3)), "table": np.zeros((3, 3))}, UP, table="table")


def test_an_object_whose_contact_below_is_hidden_stands_on_what_lies_below_its_lowest_point():
    # An orange on a board seen from above: its lowest visible points are 1.5 cm above the board's top, beyond the
    # touching distance, and 3.5 cm above the table (beyond table_distance, but a plate's would be within it).
    board = box_surface((0.3, 0.2, 0.02), (0.0, 0.0, 0.01))
    board = board[board[:, 2] > 0.001]  # the bottom face is not seen
    orange = sphere_surface(0.0375, (0.0, 0.0, 0.0575))
    orange = orange[orange[:, 2] > 0.035]
    clouds = {"board": board, "orange": orange, "table": _table_cloud()}
    gap, _ = cKDTree(board).query(orange)
    assert gap.min() > default_touch_distance()
    result = contacts(clouds, UP, table="table", plane=TABLE)
    assert result.touching == (("board", "orange"), ("board", "table"))
    assert result.support == {"board": "table", "orange": "board"}
    # A thin plate on the board, its lowest points within table_distance of the table: on the board, not the table.
    plate = box_surface((0.15, 0.15, 0.02), (0.0, 0.0, 0.03), seed=3)
    plate = plate[plate[:, 2] > 0.021]
    result = contacts({"board": board, "plate": plate, "table": _table_cloud()}, UP, table="table", plane=TABLE)
    assert result.touching == (("board", "plate"), ("board", "table"))
    assert result.support == {"board": "table", "plate": "board"}


def test_an_object_beside_a_taller_one_stands_on_the_table():
    box = box_surface((0.1, 0.1, 0.15), (0.0, 0.0, 0.075))
    box = box[box[:, 2] > 0.001]
    cup = box_surface((0.06, 0.06, 0.09), (0.0, -0.08, 0.045), seed=1)
    cup = cup[cup[:, 2] > 0.001]
    result = contacts({"box": box, "cup": cup, "table": _table_cloud()}, UP, table="table", plane=TABLE)
    assert result.support == {"box": "table", "cup": "table"}
    assert ("box", "cup") in result.touching


def test_what_lies_below_must_be_raised_above_the_table():
    # A box on a mat 5 mm thick: the mat's points under the box are not raised (within 1 cm of the table), so what
    # the box stands on is the table, as the segmentation would take the mat to be.
    mat = box_surface((0.3, 0.3, 0.005), (0.0, 0.0, 0.0025))
    mat = mat[mat[:, 2] > 0.001]
    box = box_surface((0.1, 0.1, 0.1), (0.0, 0.0, 0.055), seed=1)
    box = box[box[:, 2] > 0.006]
    result = contacts({"mat": mat, "box": box, "table": _table_cloud()}, UP, table="table", plane=TABLE)
    assert result.support["box"] == "table"
    raised = contacts({"mat": mat, "box": box, "table": _table_cloud()}, UP, table="table", plane=TABLE, raised=0.001)
    assert raised.support["box"] == "mat"  # with a lower bar, the mat is what lies below


def test_an_object_on_the_table_is_on_the_table_even_when_its_centroid_is_over_a_neighbours_footprint():
    # A tall holder on the table with a spoon lying against its foot; a few of the holder's points went to the
    # spoon, so the spoon's footprint holds the holder's centroid. The holder stands on the table.
    holder = box_surface((0.08, 0.08, 0.14), (0.0, 0.0, 0.07))
    holder = holder[holder[:, 2] > 0.001]
    spoon = box_surface((0.22, 0.05, 0.025), (0.15, 0.0, 0.0125), seed=1)
    spoon = np.vstack([spoon[spoon[:, 2] > 0.001], holder[holder[:, 0] < -0.035][:20]])
    clouds = {"holder": holder, "spoon": spoon, "table": _table_cloud()}
    result = contacts(clouds, UP, table="table", plane=TABLE)
    assert result.support == {"holder": "table", "spoon": "table"}
    assert ("holder", "spoon") in result.touching


def test_the_sensor_noise_and_the_raised_height_are_checked():
    with pytest.raises(CloudError, match="non-negative"):
        contacts({"a": np.zeros((3, 3))}, UP, sensor_noise=-0.001)
    with pytest.raises(CloudError, match="non-negative"):
        contacts({"a": np.zeros((3, 3))}, UP, raised=float("nan"))
