"""Precondition (keyframe 0) and topology checks on scenes the paper does not show."""

from conftest import build_scene
from reasoner.analysis import analyse
from reasoner.scene import SceneObject, make_scene


def verdicts(kb, scene, main, primary=None, secondary=None):
    analysis = analyse(kb, scene, main, primary, secondary)
    return {entry.action: analysis.verdict(entry.action) for entry in analysis.actions}, analysis


def test_lone_object_on_a_table(kb):
    scene = build_scene({"table": None, "cup": "table"})
    result, analysis = verdicts(kb, scene, "cup")
    assert analysis.topology == (1,)
    for action in ("push", "grasp", "cut", "chop", "punch"):
        assert result[action] == "permitted", action
    # nothing to separate from or join: every action needing a primary or secondary object fails
    for action in ("push_apart", "push_together", "put_on_top", "pick_and_place"):
        assert result[action] == "denied", action
    # the table rests on nothing, so there is nowhere to take the cup down to
    assert result["take_down"] == "denied"
    assert any("table rests on nothing" in r for r in analysis.entries("take_down")[0].reasons)
    assert result["stir"] == "needs_knowledge"


def test_tower_of_three(kb):
    scene = build_scene({"table": None, "bottom": "table", "middle": "bottom", "top": "middle"})
    top, _ = verdicts(kb, scene, "top")
    middle, middle_analysis = verdicts(kb, scene, "middle")
    bottom, _ = verdicts(kb, scene, "bottom")
    # the top block rests on the middle one, which rests on the bottom one: it can be taken down
    assert top["take_down"] == "permitted"
    assert analyse(kb, scene, "top").entries("take_down")[0].bindings["secondary"] == "bottom"
    assert top["push"] == "permitted" and top["grasp"] == "permitted"
    # the middle block carries the top one (topology 3): no pushing, grasping or lifting
    assert middle_analysis.topology == (3,)
    for action in ("push", "grasp", "take_down", "cut"):
        assert middle[action] == "denied", action
    assert middle["punch"] == "permitted"
    # the bottom block likewise, and it rests on the table, which rests on nothing
    assert bottom["push"] == "denied" and bottom["take_down"] == "denied"


def test_two_touching_boxes(kb):
    scene = build_scene({"table": None, "a": "table", "b": "table"}, [("a", "b")])
    result, analysis = verdicts(kb, scene, "a", primary="b")
    assert analysis.topology == (2,)
    assert result["push_apart"] == "permitted"
    assert result["push"] == "permitted" and result["grasp"] == "permitted"
    assert result["cut"] == "denied"
    together, _ = verdicts(kb, scene, "a", secondary="b")
    assert together["push_together"] == "denied"
    reasons = analyse(kb, scene, "a", secondary="b").entries("push_together")[0].reasons
    assert any("must not touch (N), but they do" in r for r in reasons)


def test_push_together_is_permitted_for_apart_boxes(kb):
    scene = build_scene({"table": None, "a": "table", "b": "table"})
    result, _ = verdicts(kb, scene, "a", secondary="b")
    assert result["push_together"] == "permitted"


def test_hand_touching_the_main_violates_every_hand_precondition(kb):
    objects = [SceneObject("table"), SceneObject("cup", on="table"), SceneObject("gripper", hand=True)]
    scene = make_scene("holding", objects, [("gripper", "cup")])
    analysis = analyse(kb, scene, "cup")
    push = analysis.entries("push")[0]
    assert push.verdict == "denied"
    assert push.bindings["hand"] == "gripper"
    assert any("the hand gripper and the main cup must not touch" in r for r in push.reasons)


def test_primary_that_is_the_main_support_is_denied_with_a_reason(kb):
    scene = build_scene({"table": None, "board": "table", "orange": "board"})
    entry = analyse(kb, scene, "orange", primary="board").entries("push_apart")[0]
    assert entry.verdict == "denied"
    assert any("also the main support" in r for r in entry.reasons)


def test_without_a_selection_each_binding_is_its_own_entry(kb):
    scene = build_scene({"table": None, "a": "table", "b": "table", "c": "table"}, [("a", "b"), ("a", "c")])
    entries = analyse(kb, scene, "a").entries("push_apart")
    assert sorted(entry.bindings["primary"] for entry in entries) == ["b", "c"]
    assert all(entry.verdict == "permitted" for entry in entries)


def test_without_candidates_one_denied_entry_says_why(kb):
    scene = build_scene({"table": None, "a": "table"})
    entries = analyse(kb, scene, "a").entries("push_apart")
    assert len(entries) == 1 and entries[0].verdict == "denied"
    assert "no object in the scene can be the primary" in entries[0].reasons[0]


def test_permitted_action_has_primitives_bound_to_scene_objects(kb):
    scene = build_scene({"table": None, "a": "table", "b": "table"})
    entry = analyse(kb, scene, "a", secondary="b").entries("put_on_top")[0]
    assert entry.verdict == "permitted"
    texts = [p.text for p in entry.primitives]
    assert "grasp(a)" in texts and "move(b, T[above])" in texts and "release(a)" in texts
    assert [p.index for p in entry.primitives] == list(range(1, len(texts) + 1))
    denied = analyse(kb, scene, "a", secondary="b").entries("push_apart")[0]
    assert denied.primitives == ()


def test_created_role_is_not_bound_from_the_scene(kb):
    scene = build_scene({"table": None, "board": "table", "orange": "board"})
    entry = analyse(kb, scene, "orange", primary="board").entries("cut")[0]
    assert entry.verdict == "permitted"
    assert "primary" not in entry.bindings  # cut's primary is the piece it creates, not the selection


def test_analyse_without_a_main_is_a_selection_error(kb):
    import pytest

    from reasoner.errors import SelectionError

    with pytest.raises(SelectionError, match="main None is not an object"):
        analyse(kb, build_scene({"table": None, "cup": "table"}), None)
