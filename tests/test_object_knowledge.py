"""Object knowledge in scenes (reasoner/object_knowledge.py, docs/knowledge.md): each action that needs knowledge is
permitted in the kitchen and denied in the denied kitchen, by the ontology's preconditions as HermiT decides them;
without knowledge it still needs it (Table 2's scenes state none: tests/test_table2.py); an unknown fact is no false
one; labels become categories only when asked; bad knowledge is a one-line error; a classification is cached."""

from __future__ import annotations

import dataclasses
import json
import os
import subprocess
import sys

import pytest

import reasoner.classification as classification
import reasoner.object_knowledge as object_knowledge
from conftest import ROOT, SCENES
from reasoner.analysis import analyse
from reasoner.errors import SceneError
from reasoner.scene import read_scene, scene_from_dict
from reasoner.vocabulary import DENIED, NEEDS_KNOWLEDGE, PERMITTED

KITCHEN = SCENES / "knowledge" / "kitchen.json"
DENIED_KITCHEN = SCENES / "knowledge" / "kitchen_denied.json"

#: (action, main, primary, secondary) -> the knowledge that permits it in the kitchen, in the ontology's words.
PERMITTED_CELLS = {
    ("stir", "cup", None, None): ["the cup is a container", "the cup holds a liquid or loose material",
                                  "the hand holds a stirring tool"],
    ("lever", "box", None, None): ["the box is rigid", "the hand holds a lever tool"],
    ("break_off", "square", "bar", None): ["the square is a piece that can be broken off",
                                           "the square is a part of the bar"],
    ("uncover_by_pick_and_place", "lid", "pot", "bowl"): ["the lid covers the pot"],
    ("uncover_by_pushing", "lid", "pot", None): ["the lid covers the pot"],
    ("put_over", "cover", None, "bowl"): ["the cover is a cover", "the cover fits over the bowl"],
    ("push_over", "mug", None, None): ["the mug stands on a base narrow for its height, so a push tips it over"],
}
#: (action, main, primary, secondary) -> the reasons of its denial in the denied kitchen: the knowledge alone.
DENIED_CELLS = {
    ("stir", "mug", None, None): ["the mug holds no liquid or loose material to stir"],
    ("lever", "box", None, None): ["the hand holds no lever tool (a lever, a spatula, say) to wedge under the box"],
    ("break_off", "square", "plate", None): ["the square is no part of the plate"],
    ("uncover_by_pick_and_place", "lid", "cup", "bowl"): ["the lid does not cover the cup"],
    ("uncover_by_pushing", "saucer", "pot", None): ["the saucer does not cover the pot"],
    ("put_over", "apple", None, "bowl"): ["the apple is no cover", "the apple does not fit over the bowl"],
    ("push_over", "bowl", None, None): ["the bowl does not tip over when pushed (it stands steadily or lies flat, or "
                                        "is no solid object)"],
}


@pytest.fixture(autouse=True)
def own_cache(tmp_path_factory, monkeypatch):
    """One classification cache for this module's tests, in a temporary folder."""
    monkeypatch.setenv("XDG_CACHE_HOME", str(tmp_path_factory.getbasetemp() / "knowledge-cache"))


def _entry(kb, scene, action, main, primary, secondary):
    """The one entry of ``action`` with ``primary`` and ``secondary`` (where given) in the analysis of ``main``."""
    analysis = analyse(kb, scene, main)
    entries = [e for e in analysis.entries(action)
               if all(e.bindings.get(role) == obj for role, obj in (("primary", primary), ("secondary", secondary))
                      if obj is not None)]
    assert len(entries) == 1, entries
    return entries[0]


@pytest.mark.parametrize("cell", PERMITTED_CELLS, ids=lambda cell: f"{cell[0]}-{cell[1]}")
def test_each_knowledge_action_is_permitted_in_the_kitchen_by_its_knowledge(kb, cell):
    entry = _entry(kb, read_scene(KITCHEN), *cell)
    assert entry.verdict == PERMITTED, entry.reasons
    assert list(entry.knowledge) == PERMITTED_CELLS[cell] and entry.primitives


@pytest.mark.parametrize("cell", DENIED_CELLS, ids=lambda cell: f"{cell[0]}-{cell[1]}")
def test_each_knowledge_action_is_denied_in_the_denied_kitchen_by_its_knowledge_alone(kb, cell):
    entry = _entry(kb, read_scene(DENIED_KITCHEN), *cell)
    assert entry.verdict == DENIED
    assert list(entry.reasons) == DENIED_CELLS[cell]  # no touching reason: the knowledge decides


def test_the_kitchen_denied_and_permitted_cover_every_action_that_needs_knowledge_in_table_2(kb):
    table2 = {"stir", "lever", "break_off", "uncover_by_pick_and_place", "uncover_by_pushing", "put_over",
              "push_over"}
    assert {cell[0] for cell in PERMITTED_CELLS} == table2 == {cell[0] for cell in DENIED_CELLS}
    assert table2 <= {action.id for action in kb.actions if action.knowledge}


def test_without_knowledge_the_kitchen_still_needs_it(kb):
    data = json.loads(KITCHEN.read_text())
    for item in data["objects"]:
        item.pop("category", None)
        item.pop("facts", None)
    plain = scene_from_dict(data)
    for action, main, primary, secondary in PERMITTED_CELLS:
        entry = _entry(kb, plain, action, main, primary, secondary)
        assert entry.verdict == NEEDS_KNOWLEDGE and entry.reasons[0] == kb.action(action).knowledge
        assert not entry.knowledge


def test_an_unknown_fact_is_no_false_one_and_the_missing_fact_is_named(kb):
    data = json.loads(KITCHEN.read_text())
    data["objects"].append({"id": "jar", "on": "table", "category": "jar"})  # a jar whose contents nobody stated
    entry = _entry(kb, scene_from_dict(data), "stir", "jar", None, None)
    assert entry.verdict == NEEDS_KNOWLEDGE
    assert entry.reasons[0] == kb.action("stir").knowledge
    assert any("jar" in reason and "not known" in reason for reason in entry.reasons[1:]), entry.reasons


def test_a_mug_is_a_container_because_the_ontology_says_so(kb):
    data = json.loads(KITCHEN.read_text())
    for item in data["objects"]:  # the cup becomes a mug: nothing in the scene says a mug is a container
        if item["id"] == "cup":
            item["category"] = "mug"
    entry = _entry(kb, scene_from_dict(data), "stir", "cup", None, None)
    assert entry.verdict == PERMITTED and "the cup is a container" in entry.knowledge


def test_labels_are_categories_only_when_asked(kb, paper_scenes):
    scene = paper_scenes["scene1.json"]
    plain = analyse(kb, scene, "cup")
    assert plain.notes == () and plain.verdict("stir") == NEEDS_KNOWLEDGE
    labelled = analyse(kb, scene, "cup", categories_from_labels=True)
    assert "cup: the label 'cup' is taken as its category" in labelled.notes
    stir = labelled.entries("stir")[0]
    assert stir.verdict == NEEDS_KNOWLEDGE  # a cup is a container, but what it holds is not known
    assert any("cup" in r and "not known" in r for r in stir.reasons)
    assert labelled.verdict("push_over") == PERMITTED  # a cup tips over: its category says so


@pytest.mark.parametrize("change, message", [
    ({"category": "spaceship"}, "names the category 'spaceship', which the ontology lacks"),
    ({"facts": [["paints", "table"]]}, "states the relation 'paints', which the ontology lacks"),
    ({"facts": [["holds", "water"]]}, "only the hand holds things"),
    ({"facts": [["covers", "mug"]]}, "cup covers mug means they touch, but the scene does not say so"),
    ({"facts": [["contains", "ghost"]]}, "names 'ghost', which is not an object of the scene"),
    ({"facts": [["contains", "cup"]]}, "is about the object itself"),
    ({"facts": [["contains", {"some": "unicorn"}]]}, "a category the ontology lacks"),
    ({"facts": [["contains"]]}, r"is none of \[relation, id\]"),
])
def test_bad_knowledge_is_a_one_line_error(kb, change, message):
    data = json.loads(KITCHEN.read_text())
    for item in data["objects"]:
        if item["id"] == "cup":
            item.update(change)
    with pytest.raises(SceneError, match=message):
        analyse(kb, scene_from_dict(data), "cup")


@pytest.mark.parametrize("objects, touching, clash, innocent", [
    ([{"id": "pot", "on": "table", "category": "pot"}, {"id": "cup", "on": "table", "category": "cup"},
      {"id": "lid", "on": "pot", "category": "lid", "facts": [["covers", "pot"], ["covers", "cup"]]}],
     [["lid", "cup"]], ["lid covers pot", "lid covers cup"], ["is a pot", "is a cup", "is a lid"]),
    ([{"id": "water", "on": "table", "category": ["liquid", "container"]}], [],
     ["water is a liquid", "water is a container"], []),
    ([{"id": "cup", "on": "table", "category": ["cup", "empty container"], "facts": [["contains", "water"]]},
      {"id": "water", "on": "cup", "category": "water"}], [],
     ["cup is an empty container", "cup contains water"], ["cup is a cup", "is a water"]),
], ids=["a lid covering two containers", "a liquid that is a container", "an empty cup with water in it"])
def test_contradictory_knowledge_is_refused_in_one_line_naming_the_clashing_statements(kb, objects, touching, clash,
                                                                                       innocent, tmp_path):
    data = {"name": "contradiction", "objects": [{"id": "table"}, *objects], "touching": touching}
    path = tmp_path / "scene.json"
    path.write_text(json.dumps(data))
    done = subprocess.run([sys.executable, "-m", "reasoner.cli", "analyze", str(path), "--main", objects[0]["id"]],
                          capture_output=True, text=True, cwd=ROOT)
    assert done.returncode == 2 and done.stdout == ""
    assert done.stderr.count("\n") == 1 and "HermiT finds it inconsistent" in done.stderr
    assert all(statement in done.stderr for statement in clash)  # the statements that clash, and no other
    assert not any(statement in done.stderr for statement in innocent)
    assert f"(about {clash[0].split()[0]})" in done.stderr  # the subject of the clashing statements


def test_a_classification_is_cached_and_not_made_again(kb, monkeypatch):
    scene = read_scene(KITCHEN)
    object_knowledge._decided.cache_clear()  # decided afresh here, so that this test's cache folder holds it
    first = analyse(kb, scene, "cup").entries("stir")[0]
    object_knowledge._decided.cache_clear()  # a new process, as it were: only the disk cache is left

    def no_java(*args):
        raise AssertionError("the classification ran again")

    monkeypatch.setattr(classification, "classify", no_java)
    again = analyse(kb, scene, "cup").entries("stir")[0]
    assert again == first and again.verdict == PERMITTED
    changed = dataclasses.replace(scene, objects=tuple(dataclasses.replace(obj, facts=()) if obj.id == "cup" else obj
                                                       for obj in scene.objects))
    with pytest.raises(AssertionError, match="ran again"):  # other knowledge: classified afresh
        analyse(kb, changed, "cup")


def test_afford_analyze_shows_the_knowledge_used(tmp_path):
    done = subprocess.run([sys.executable, "-m", "reasoner.cli", "analyze", str(KITCHEN), "--main", "cup", "--json"],
                          capture_output=True, text=True, cwd=ROOT,
                          env={**os.environ, "XDG_CACHE_HOME": str(tmp_path)})
    assert done.returncode == 0, done.stderr
    stir = next(e for e in json.loads(done.stdout)["actions"] if e["action"] == "stir")
    assert stir["verdict"] == PERMITTED and stir["knowledge"] == PERMITTED_CELLS[("stir", "cup", None, None)]
    text = subprocess.run([sys.executable, "-m", "reasoner.cli", "analyze", str(SCENES / "scene1.json"), "--main",
                           "cup", "--categories-from-labels"], capture_output=True, text=True, cwd=ROOT,
                          env={**os.environ, "XDG_CACHE_HOME": str(tmp_path)})
    assert text.returncode == 0 and "note: cup: the label 'cup' is taken as its category" in text.stdout


def test_the_sparql_example_lists_the_knowledge_each_permitted_action_took(kb):
    from reasoner.affordance_graph import full_graph
    from reasoner.result_formats import sparql_text

    text = (ROOT / "queries" / "examples" / "decided_by_knowledge.rq").read_text()
    answer = json.loads(sparql_text(text, full_graph(kb, read_scene(KITCHEN)), "decided_by_knowledge.rq", "json"))
    rows = {(row["object"]["value"], row["action"]["value"], row["knowledge"]["value"])
            for row in answer["results"]["bindings"]}
    for (action, main, _, _), knowledge in PERMITTED_CELLS.items():
        assert {(main, action, text) for text in knowledge} <= rows
    analysis = {main: analyse(kb, read_scene(KITCHEN), main) for main in {row[0] for row in rows}}
    for main, action, used in rows:  # and nothing the analysis does not say
        assert any(used in entry.knowledge for entry in analysis[main].entries(action) if entry.verdict == PERMITTED)
