"""The reduction of a main object's touching graph to the subgraphs of Fig. 4 (queries/topology.rq)."""

from conftest import build_scene
from reasoner.analysis import analyse, scene_facts
from reasoner.topology import Subgraph
from reasoner.scene import SceneObject, make_scene


def subgraphs(scene, main):
    return scene_facts(scene).subgraphs(main)


def test_type_1_main_touches_only_its_support():
    scene = build_scene({"table": None, "plate": "table"})
    assert subgraphs(scene, "plate") == (Subgraph(None, 1),)


def test_type_2_neighbour_on_the_same_support():
    scene = build_scene({"table": None, "apple": "table", "box": "table"}, [("apple", "box")])
    assert subgraphs(scene, "apple") == (Subgraph("box", 2),)


def test_type_2_neighbour_touching_the_support_without_resting_on_it():
    scene = build_scene({"table": None, "plate": "table", "apple": "plate", "wall": "table"},
                        [("apple", "wall"), ("wall", "plate")])
    assert subgraphs(scene, "apple") == (Subgraph("wall", 2),)


def test_type_3_neighbour_not_touching_the_support():
    scene = build_scene({"table": None, "pedestal": "table", "jar": "pedestal"})
    assert subgraphs(scene, "pedestal") == (Subgraph("jar", 3),)


def test_type_3_object_resting_on_the_main_counts_as_a_neighbour():
    scene = build_scene({"table": None, "box": "table", "cube": "box", "ball": "cube"})
    assert subgraphs(scene, "cube") == (Subgraph("ball", 3),)
    assert subgraphs(scene, "box") == (Subgraph("cube", 3),)


def test_mixed_types_one_subgraph_per_neighbour():
    # scene 2's yellow pedestal: the apple beside it on the green plate, the jar on top of it
    scene = build_scene({"table": None, "plate": "table", "pedestal": "plate", "apple": "plate", "jar": "pedestal"},
                        [("apple", "pedestal")])
    assert subgraphs(scene, "pedestal") == (Subgraph("apple", 2), Subgraph("jar", 3))


def test_main_with_no_support_has_no_subgraph():
    scene = build_scene({"table": None, "cup": "table"})
    assert subgraphs(scene, "table") is None


def test_main_with_no_support_is_reported_with_empty_topology_and_denied(kb):
    scene = build_scene({"table": None, "cup": "table"})
    analysis = analyse(kb, scene, "table")
    assert analysis.topology == () and analysis.support is None
    push = analysis.entries("push")[0]
    assert push.verdict == "denied"
    assert any("rests on nothing" in reason for reason in push.reasons)


def test_hand_touching_the_main_is_no_neighbour():
    objects = [SceneObject("table"), SceneObject("cup", on="table"), SceneObject("gripper", hand=True)]
    scene = make_scene("hand", objects, [("gripper", "cup")])
    assert subgraphs(scene, "cup") == (Subgraph(None, 1),)


def test_analysis_reports_topology_in_neighbour_order(kb, paper_scenes):
    analysis = analyse(kb, paper_scenes["scene2.json"], "yellow_pedestal")
    assert analysis.topology == (2, 3)
    assert [s.neighbour for s in analysis.subgraphs] == ["apple", "jar"]
