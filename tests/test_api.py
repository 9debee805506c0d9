"""The Python API's boundary: an argument of the wrong type raises the documented AffordanceError subclass with a
one-line message, and an analysis answers for an action it lacks alike in verdict() and entries()."""

import pytest

from conftest import SCENES
from reasoner.affordance_graph import full_graph
from reasoner.analysis import analyse, analyse_all
from reasoner.errors import OntologyError, SceneError, SelectionError
from reasoner.grounding import ground_analysis
from reasoner.scene import read_scene

SCENE_PATH = str(SCENES / "scene1.json")


@pytest.fixture(scope="module")
def scene():
    return read_scene(SCENE_PATH)


@pytest.mark.parametrize("call, error, message", [
    (lambda kb, scene: analyse(kb, SCENE_PATH, "cup"), SceneError, "the scene must be of type Scene"),
    (lambda kb, scene: analyse(None, scene, "cup"), OntologyError, "the knowledge base must be of type KnowledgeBase"),
    (lambda kb, scene: analyse_all(kb, None), SceneError, "the scene must be of type Scene"),
    (lambda kb, scene: full_graph(kb, SCENE_PATH), SceneError, "the scene must be of type Scene"),
    (lambda kb, scene: full_graph("kb", scene), OntologyError, "the knowledge base must be of type KnowledgeBase"),
    (lambda kb, scene: ground_analysis(kb, scene, None), SelectionError, "the analysis must be of type Analysis"),
    (lambda kb, scene: ground_analysis(kb, None, analyse(kb, scene, "cup")), SceneError, "must be of type Scene"),
])
def test_an_argument_of_the_wrong_type_raises_the_documented_error(kb, scene, call, error, message):
    with pytest.raises(error) as raised:
        call(kb, scene)
    assert message in str(raised.value) and "\n" not in str(raised.value)


def test_entries_and_verdict_both_raise_key_error_for_an_action_the_analysis_lacks(kb, scene):
    analysis = analyse(kb, scene, "cup")
    assert analysis.entries("push") and analysis.verdict("push") == "permitted"
    with pytest.raises(KeyError):
        analysis.verdict("nope")
    with pytest.raises(KeyError):
        analysis.entries("nope")
