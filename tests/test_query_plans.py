"""The scene queries compiled into plans (reasoner.query_plans) answer as rdflib's SPARQL engine does over the scene's
RDF graph, row for row, unbound and with a variable bound; a query the plans do not cover is refused."""

import random
from collections import Counter

import pytest
from rdflib import Literal
from rdflib.plugins.sparql.parserutils import CompValue

from conftest import SCENES
from reasoner import query_plans, queries
from reasoner.algebra_cache import query_algebra
from reasoner.query_plans import PLAN_TERMS, Lit, TripleIndex, compiled, plan_term, run_plan
from reasoner.scene import SceneObject, make_scene, read_scene, scene_statements, scene_to_graph

SCENE_QUERIES = ("scene_objects", "touching", "topology")


def random_scene(seed: int):
    """A table with stacks, side contacts and a hand that holds one object (seeded)."""
    rng = random.Random(seed)
    objects = [SceneObject("table", label='a "table"'), SceneObject("gripper", hand=True)]
    for i in range(1, 25):
        support = "table" if i == 1 or rng.random() < 0.6 else f"o{rng.randrange(1, i)}"
        objects.append(SceneObject(f"o{i}", label=f"object {i}" if i % 3 else None, on=support))
    touching = {tuple(sorted((f"o{a}", f"o{b}"))) for a, b in (rng.sample(range(1, 25), 2) for _ in range(15))}
    touching.add(("gripper", "o1"))
    return make_scene(f"random {seed}", objects, sorted(touching), comment="for the plans")


SCENES_TRIED = [read_scene(SCENES / name) for name in ("scene1.json", "scene2.json", "scene3.json",
                                                      "knowledge/kitchen.json")] + [random_scene(s) for s in range(3)]


def _rdflib_rows(name, graph, **bindings) -> Counter:
    rows = queries.run(name, graph, **{key: Literal(value) for key, value in bindings.items()})
    return Counter(tuple((key, plan_term(value)) for key, value in row.asdict().items()) for row in rows)


def _plan_rows(name, index, **bindings) -> Counter:
    rows = run_plan(name, index, **{key: Lit(value) for key, value in bindings.items()})
    return Counter(tuple(row.items()) for row in rows)


@pytest.mark.parametrize("scene", SCENES_TRIED, ids=lambda scene: scene.name)
def test_each_scene_query_gives_rdflibs_rows(scene):
    graph, index = scene_to_graph(scene), TripleIndex(scene_statements(scene, PLAN_TERMS))
    for name in SCENE_QUERIES:
        theirs = _rdflib_rows(name, graph)
        assert theirs and _plan_rows(name, index) == theirs, name


@pytest.mark.parametrize("scene", SCENES_TRIED, ids=lambda scene: scene.name)
def test_a_bound_variable_gives_rdflibs_rows(scene):
    graph, index = scene_to_graph(scene), TripleIndex(scene_statements(scene, PLAN_TERMS))
    for obj in (*scene.ids, "nothing_of_the_scene"):
        assert _plan_rows("topology", index, main=obj) == _rdflib_rows("topology", graph, main=obj), obj
        assert _plan_rows("touching", index, a=obj) == _rdflib_rows("touching", graph, a=obj), obj


def test_the_rows_come_in_the_querys_order():
    scene = read_scene(SCENES / "scene2.json")
    graph, index = scene_to_graph(scene), TripleIndex(scene_statements(scene, PLAN_TERMS))
    mine = [(row["main"].value, row.get("neighbour", Lit("")).value) for row in run_plan("topology", index)]
    theirs = [(str(row.main), str(row.neighbour or "")) for row in queries.run("topology", graph)]
    assert len(mine) > 5 and mine == theirs


def test_a_query_beyond_the_plans_is_refused():
    with pytest.raises(ValueError, match="do not compile|no form"):
        compiled("actions")  # property paths (rdfs:subClassOf+)


def _tree(node):
    """An algebra tree with every node's name and class kept, for comparing two trees."""
    if isinstance(node, CompValue):
        return (type(node).__name__, node.name, tuple((key, _tree(value)) for key, value in node.items()))
    if isinstance(node, (list, tuple)):
        return (type(node).__name__, tuple(_tree(value) for value in node))
    if isinstance(node, set):
        return ("set", frozenset(_tree(value) for value in node))
    if isinstance(node, dict):
        return ("dict", tuple((_tree(key), _tree(value)) for key, value in node.items()))
    return (type(node).__name__, node)


@pytest.mark.parametrize("name", SCENE_QUERIES)
def test_a_querys_algebra_is_read_back_from_the_cache_as_parsed(name, tmp_path, monkeypatch):
    monkeypatch.setenv("XDG_CACHE_HOME", str(tmp_path))
    parsed = queries.prepared(name).algebra
    assert _tree(query_algebra(name)) == _tree(parsed)  # parsed, and written
    assert list((tmp_path / "affordances").glob(f"query-{name}.json"))
    cached = query_algebra(name)
    assert cached is not parsed and _tree(cached) == _tree(parsed)
    # the plan compiled from the cached algebra answers as the shipped query does
    index = TripleIndex(scene_statements(SCENES_TRIED[0], PLAN_TERMS))
    plan = query_plans._pattern(cached.p)
    assert [dict(row) for row in plan(index, {})] == run_plan(name, index)


def test_a_damaged_cache_entry_is_parsed_afresh(tmp_path, monkeypatch):
    monkeypatch.setenv("XDG_CACHE_HOME", str(tmp_path))
    query_algebra("touching")
    entry = tmp_path / "affordances/query-touching.json"
    entry.write_text(entry.read_text().replace('"a"', '"b"'))  # the digest no longer matches
    assert _tree(query_algebra("touching")) == _tree(queries.prepared("touching").algebra)
    entry.write_text("{}")
    assert _tree(query_algebra("touching")) == _tree(queries.prepared("touching").algebra)
