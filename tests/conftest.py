"""Shared fixtures: the shipped knowledge base, the paper scenes, and a helper to build scenes in code."""

from pathlib import Path

import pytest

from reasoner.knowledge import load_knowledge_base
from reasoner.scene import SceneObject, make_scene, read_scene

ROOT = Path(__file__).resolve().parent.parent
SCENES = ROOT / "scenes"


@pytest.fixture(scope="session")
def kb():
    """The shipped ontology, read afresh (not from the cache) once per test session."""
    return load_knowledge_base(cache=False)


@pytest.fixture(scope="session")
def paper_scenes():
    """The three scenes of the paper's Fig. 7, by file name."""
    return {name: read_scene(SCENES / name) for name in ("scene1.json", "scene2.json", "scene3.json")}


def build_scene(on: dict, touching=(), name="test"):
    """A scene from {object: support or None} and extra touching pairs."""
    return make_scene(name, [SceneObject(obj, on=support) for obj, support in on.items()], touching)
