"""The graph of afford sparql and afford export: one affordance per main object and action with its verdict over
all bindings, the bindings under which it is permitted and the other bindings' reasons grouped; every binding with
--all-bindings; one main's affordances with --main. Checked against the analysis it asserts."""

from collections import Counter

import pytest
from rdflib import Literal, URIRef
from rdflib.namespace import RDF

from conftest import ROOT, SCENES
from reasoner.affordance_graph import full_graph
from reasoner.analysis import analyse_all, summarise
from reasoner.cli import main as afford
from reasoner.errors import SelectionError
from reasoner.scene import read_scene, scene_namespace
from reasoner.vocabulary import AFF, PERMITTED


@pytest.fixture(scope="module")
def scene2(kb):
    """Scene 2, its analyses, its compact graph and its graph with every binding (both in rdflib's store, whose
    literals come back as they were added)."""
    scene = read_scene(SCENES / "scene2.json")
    return (scene, tuple(analyse_all(kb, scene)), full_graph(kb, scene, engine="rdflib"),
            full_graph(kb, scene, engine="rdflib", all_bindings=True))


def _affordance(scene, main, action) -> URIRef:
    return scene_namespace(scene.name)[f"affordance/{main}/{action}"]


def _roles(graph, binding) -> dict[str, str]:
    return {str(graph.value(a, AFF.assignedRole)).split("#")[1]: str(graph.value(graph.value(a, AFF.assignedObject),
                                                                                 AFF.objectId))
            for a in graph.objects(binding, AFF.hasRoleAssignment)}


def test_one_affordance_per_main_and_action_with_its_verdict_over_all_bindings(kb, scene2):
    scene, analyses, graph, _ = scene2
    assert len(set(graph.subjects(RDF.type, AFF.Affordance))) == len(analyses) * len(kb.actions)
    for analysis in analyses:
        for action in kb.actions:
            node = _affordance(scene, analysis.main, action.id)
            assert graph.value(node, AFF.hasVerdict) == AFF[analysis.verdict(action.id)]
            assert graph.value(node, AFF.bindingCount).toPython() == len(analysis.entries(action.id))
            assert graph.value(node, AFF.forMain) == scene_namespace(scene.name)[analysis.main]


def test_the_permitted_bindings_are_the_permitted_entries_with_their_roles_but_main_and_hand(scene2):
    scene, analyses, graph, _ = scene2
    permitted, distinct = 0, set()
    for analysis in analyses:
        for action in {entry.action for entry in analysis.actions}:
            node = _affordance(scene, analysis.main, action)
            expected = sorted(sorted((r, o) for r, o in entry.bindings.items() if r not in ("main", "hand"))
                              for entry in analysis.entries(action) if entry.verdict == PERMITTED)
            found = sorted(sorted(_roles(graph, b).items()) for b in graph.objects(node, AFF.permittedBinding))
            assert found == expected, (analysis.main, action)
            permitted += len(found)
            distinct |= {(action, tuple(roles)) for roles in found}
    # one node per action and role assignments, shared by the mains permitted under it
    assert permitted > len(distinct) > 20 and len(set(graph.subjects(RDF.type, AFF.Binding))) == len(distinct)
    assert not set(graph.subjects(RDF.type, AFF.BoundStep)) and not set(graph.subject_objects(AFF.hasBinding))


def test_a_permitted_binding_is_named_by_its_action_and_role_assignments(kb):
    scene = read_scene(SCENES / "scene2.json")
    graph = full_graph(kb, scene, engine="rdflib")
    ns = scene_namespace(scene.name)
    binding = ns["binding/put_on_top/main_support/green_plate/secondary/blue_plate/secondary_support/board"]
    assert (_affordance(scene, "apple", "put_on_top"), AFF.permittedBinding, binding) in graph
    assert _roles(graph, binding) == {"main_support": "green_plate", "secondary": "blue_plate",
                                      "secondary_support": "board"}


def test_denials_group_the_reasons_of_the_other_bindings_with_their_counts(kb, scene2):
    scene, analyses, graph, _ = scene2
    for analysis in analyses:
        summary = summarise(kb, scene, analysis.main)  # its reasons grouped as tests/test_summaries.py checks
        for action in summary.actions:
            node = _affordance(scene, analysis.main, action.action)
            found = {str(graph.value(d, AFF.reason)): graph.value(d, AFF.deniedBindings).toPython()
                     for d in graph.objects(node, AFF.hasDenial)}
            assert found == dict(action.denials), (analysis.main, action)
            listed = Counter(reason for entry in analysis.entries(action.action) for reason in set(entry.reasons))
            assert sum(found.values()) == sum(listed.values())  # grouped, the same bindings denied
    reasons = list(graph.objects(None, AFF.reason))
    assert len(reasons) == len(set(graph.subjects(RDF.type, AFF.Denial))) > 100


def test_all_bindings_adds_every_binding_with_its_verdict_reasons_and_steps(scene2):
    scene, analyses, compact, full = scene2
    assert set(compact) <= set(full)  # the same affordances, permitted bindings and denials, with more beside
    assert len(full) > len(compact)
    for analysis in analyses:
        for action in {entry.action for entry in analysis.actions}:
            node = _affordance(scene, analysis.main, action)
            bindings = sorted(full.objects(node, AFF.hasBinding), key=lambda b: int(str(b).rsplit("/", 1)[1]))
            entries = analysis.entries(action)
            assert len(bindings) == len(entries)
            for binding, entry in zip(bindings, entries):
                assert full.value(binding, AFF.hasVerdict) == AFF[entry.verdict]
                assert sorted(str(r) for r in full.objects(binding, AFF.reason)) == sorted(entry.reasons)
                steps = sorted(str(full.value(s, AFF.boundIndex)) + str(full.value(s, AFF.boundObject))
                               for s in full.objects(binding, AFF.hasBoundStep))
                assert len(steps) == len(entry.primitives)


def test_main_gives_the_affordances_of_one_object(kb):
    scene = read_scene(SCENES / "scene2.json")
    graph = full_graph(kb, scene, engine="rdflib", main="apple")
    mains = {graph.value(a, AFF.forMain) for a in graph.subjects(RDF.type, AFF.Affordance)}
    assert mains == {scene_namespace(scene.name)["apple"]}
    assert len(set(graph.subjects(RDF.type, AFF.Affordance))) == len(kb.actions)
    with pytest.raises(SelectionError, match="main 'mug' is not an object of scene 'scene 2'"):
        full_graph(kb, scene, main="mug")
    with pytest.raises(SelectionError, match="'hand' is the robot's hand"):
        full_graph(kb, scene, main="hand")


def test_the_command_line_takes_main_and_all_bindings(tmp_path, capsys):
    query = ROOT / "queries/examples/why_denied.rq"
    assert afford(["sparql", str(SCENES / "scene2.json"), str(query), "--main", "apple", "--format", "csv"]) == 0
    rows = capsys.readouterr().out.splitlines()
    assert rows[0] == "object,action,reason,bindings" and {row.split(",")[0] for row in rows[1:]} == {"apple"}
    count = tmp_path / "count.rq"
    count.write_text("PREFIX aff: <https://w3id.org/manipulation-affordances/ontology#> "
                     "SELECT (COUNT(?b) AS ?n) WHERE { ?a aff:hasBinding ?b }")
    for flags in ([], ["--all-bindings"]):
        assert afford(["sparql", str(SCENES / "scene1.json"), str(count), "--format", "csv", *flags]) == 0
        counted = int(capsys.readouterr().out.split()[1])
        assert counted > 100 if flags else counted == 0
    assert afford(["sparql", str(SCENES / "scene2.json"), str(query), "--main", "mug"]) == 2
    captured = capsys.readouterr()
    assert captured.out == "" and captured.err.count("\n") == 1 and "main 'mug' is not an object" in captured.err


def test_the_example_queries_answer_on_the_compact_graph(scene2):
    scene, _, graph, _ = scene2
    rows = [tuple(str(v) for v in row) for row in graph.query((ROOT / "queries/examples/why_denied.rq").read_text())]
    cut = [row for row in rows if row[:2] == ("apple", "cut")]
    assert cut == [("apple", "cut", "topology: the main apple touches yellow_pedestal, which also touches its support "
                    "green_plate (topology 2), which cut does not permit (it permits topology 1)", "1")]
    assert len(rows) == len(set(rows))  # one row per reason
    apple = [tuple(str(v) if v is not None else "" for v in row)
             for row in graph.query((ROOT / "queries/examples/permitted_actions_on_the_apple.rq").read_text())]
    assert ("put_on_top", "", "blue_plate", "green_plate", "board") in apple
    assert Literal("apple") in set(graph.objects(None, AFF.objectId))
