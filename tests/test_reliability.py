"""Issue 14, the reasoner's side: bounded work for small inputs (ontology files, SPARQL queries, imports), a
thread-safe API, an ontology that cannot rebind the fixed roles or hide an action, a cache that is checked, and the
README's promises on bad input (one line, never a traceback; the same output on every run). The cloud readers'
side is tests/geometry/test_cloud_headers.py and tests/geometry/test_readers_fuzz.py."""

import dataclasses
import json
import os
import re
import signal
import subprocess
import sys
import textwrap
import time
from pathlib import Path

import pytest
from rdflib import BNode, Graph, Literal, URIRef
from rdflib.namespace import OWL, RDF, RDFS

from conftest import ROOT, SCENES, build_scene
from reasoner import knowledge, rdfxml
from reasoner.analysis import analyse
from reasoner.errors import OntologyError, QueryError, SceneError, SelectionError
from reasoner.knowledge import DEFAULT_ONTOLOGY, load_knowledge_base
from reasoner.scene import Scene, SceneObject, make_scene, read_scene, scene_to_dict
from reasoner.vocabulary import AFF, ONTOLOGY_IRI

SHIPPED = Path(DEFAULT_ONTOLOGY).read_text(encoding="utf-8")


def afford(*args, env=None, timeout=300):
    """Run ``afford`` in a fresh process; return (exit code, stdout, stderr)."""
    done = subprocess.run([sys.executable, "-m", "reasoner.cli", *map(str, args)], capture_output=True, text=True,
                          cwd=ROOT, env=env, timeout=timeout)
    return done.returncode, done.stdout, done.stderr


def one_line_error(code, out, err, message=""):
    return code == 2 and out == "" and err.count("\n") == 1 and err.startswith("afford: error: ") \
        and message in err and "Traceback" not in err


def shipped_graph() -> Graph:
    graph = Graph()
    graph.parse(DEFAULT_ONTOLOGY, format="xml")
    return graph


def written(graph: Graph, path: Path) -> Path:
    graph.serialize(path, format="xml")
    return path


def with_comment(text: str) -> str:
    """The shipped ontology with ``text`` (RDF/XML character data) at the end of its first comment."""
    at = SHIPPED.index("</rdfs:comment>")
    return SHIPPED[:at] + text + SHIPPED[at:]


# ---------------------------------------------------------------- 2. bounded work

def test_a_literal_arriving_in_many_pieces_is_read_in_linear_time(tmp_path):
    # rdflib alone appends each piece to a string: 300,000 pieces (an &amp; in each) took about 25 s
    path = tmp_path / "pieces.owl"
    path.write_text(with_comment("ab&amp;" * 300_000), encoding="utf-8")
    started = time.perf_counter()
    graph = rdfxml.read_rdfxml(path, OntologyError)
    seconds = time.perf_counter() - started
    comment = next(str(o) for o in graph.objects(None, RDFS.comment) if str(o).endswith("ab&" * 10))
    assert comment.endswith("ab&" * 300_000) and seconds < 10


def test_a_literal_longer_than_the_limit_is_refused_before_rdflib_reads_it(tmp_path):
    # a 700 KB file whose 200-character entity, used 40,000 times, makes a literal of 8 million characters
    text = re.sub(r"\A<\?xml[^>]*\?>", lambda m: m.group(0) + f'\n<!DOCTYPE rdf:RDF [<!ENTITY e "{"x" * 200}">]>',
                  with_comment("&e;" * 40_000), count=1)
    path = tmp_path / "entity.owl"
    path.write_text(text, encoding="utf-8")
    started = time.perf_counter()
    with pytest.raises(OntologyError, match=f"holds a literal longer than {rdfxml.MAX_LITERAL:,} characters"):
        load_knowledge_base(path, cache=False)
    assert time.perf_counter() - started < 5


def test_an_xml_literal_with_elements_is_refused_and_one_of_text_is_read(tmp_path):
    at = SHIPPED.index("<rdfs:comment")
    end = SHIPPED.index("</rdfs:comment>", at)
    head = SHIPPED[:at] + '<rdfs:comment rdf:parseType="Literal">'
    path = tmp_path / "literal.owl"
    path.write_text(head + "<b>x</b>" * 2000 + SHIPPED[end:], encoding="utf-8")  # rdflib: over a minute
    started = time.perf_counter()
    with pytest.raises(OntologyError, match="holds an XML literal"):
        load_knowledge_base(path, cache=False)
    assert time.perf_counter() - started < 5
    path.write_text(head + "plain text" + SHIPPED[end:], encoding="utf-8")
    assert len(load_knowledge_base(path, cache=False).actions) == 35


def test_an_ontology_file_over_the_size_limit_is_refused_before_it_is_read(tmp_path, monkeypatch):
    path = tmp_path / "large.owl"
    path.write_text(SHIPPED, encoding="utf-8")
    monkeypatch.setattr(rdfxml, "MAX_ONTOLOGY_BYTES", 1000)
    monkeypatch.setattr(rdfxml, "scan", lambda *_: pytest.fail("the file was read"))
    with pytest.raises(OntologyError, match=r"bytes, more than the 1,000 an ontology file may have"):
        load_knowledge_base(path, cache=False)


def test_a_numeric_literal_in_another_script_is_refused(tmp_path):
    text = re.sub(r"(stepIndex[^>]*>)1(<)", "\\g<1>\u0661\\g<2>", SHIPPED, count=1)  # an Arabic-Indic 1
    path = tmp_path / "digits.owl"
    path.write_text(text, encoding="utf-8")
    with pytest.raises(OntologyError, match="is not of that datatype's form"):
        load_knowledge_base(path, cache=False)


CATASTROPHIC = 'SELECT ?x WHERE { BIND("aaaaaaaaaaaaaaaaaaaaaaaaaaaaaaaaaaaaaaaaaaaab" AS ?x) FILTER(REGEX(?x, "^(a+)+$")) }'


@pytest.mark.parametrize("query, engine", [
    (CATASTROPHIC, "rdflib"),
    ("SELECT (COUNT(*) AS ?n) WHERE { ?a ?b ?c . ?d ?e ?f . ?g ?h ?i }", "oxigraph"),
], ids=["catastrophic regex in rdflib", "cartesian count in oxigraph"])
def test_a_query_past_its_time_limit_ends_in_one_line(kb, query, engine):
    from reasoner.affordance_graph import full_graph
    from reasoner.result_formats import sparql_text
    from reasoner.queries import with_time_limit

    graph = full_graph(kb, read_scene(SCENES / "scene1.json"), engine)
    started = time.perf_counter()
    with pytest.raises(QueryError, match=r"^q: the query ran longer than 2 s, the time limit \(--timeout"):
        with_time_limit(lambda: sparql_text(query, graph, "q"), 2, "q")
    assert time.perf_counter() - started < 60


def test_afford_sparql_ends_a_query_past_its_time_limit_in_one_line(tmp_path):
    path = tmp_path / "slow.rq"
    path.write_text("SELECT (COUNT(*) AS ?n) WHERE { ?a ?b ?c . ?d ?e ?f . ?g ?h ?i }")
    code, out, err = afford("sparql", SCENES / "scene1.json", path, "--timeout", "2")
    assert one_line_error(code, out, err, "the query ran longer than 2 s, the time limit (--timeout")


def test_oxigraph_answers_a_catastrophic_regular_expression_at_once(tmp_path):
    path = tmp_path / "regex.rq"
    path.write_text(CATASTROPHIC)  # Oxigraph's regular expressions (Rust's regex crate) run in linear time
    code, out, err = afford("sparql", SCENES / "scene1.json", path, "--timeout", "20", "--format", "csv")
    assert code == 0 and out.splitlines() == ["x"] and err == ""


def test_the_default_time_limit_is_documented_and_a_bad_one_refused(tmp_path):
    from reasoner.queries import DEFAULT_TIME_LIMIT

    assert DEFAULT_TIME_LIMIT == 60.0
    assert "--timeout" in (ROOT / "docs/reasoning.md").read_text() and "60 s" in (ROOT / "docs/reasoning.md").read_text()
    query = ROOT / "queries/examples/objects_that_afford_grasping.rq"
    for bad in ("-1", "soon", "inf", "nan"):
        assert one_line_error(*afford("sparql", SCENES / "scene1.json", query, "--timeout", bad), "--timeout: expected")
    code, out, _ = afford("sparql", SCENES / "scene1.json", query, "--timeout", "0", "--format", "csv")
    assert code == 0 and out.splitlines() == ["object", "apple", "box", "cup"]


def test_a_query_error_inside_the_limited_process_is_still_the_query_error(tmp_path):
    path = tmp_path / "bad.rq"
    path.write_text("SELECT * WHERE { ?s ?p ?o } GROUP BY ?s")  # rdflib reads it, Oxigraph refuses it as SPARQL does
    assert one_line_error(*afford("sparql", SCENES / "scene1.json", path), "not a valid SPARQL query (error at 1:")


def _importing(tmp_path, target: str) -> Path:
    graph = shipped_graph()
    graph.add((URIRef(ONTOLOGY_IRI), OWL.imports, URIRef(target)))
    return written(graph, tmp_path / "importing.owl")


@pytest.mark.parametrize("target, message", [
    ("file:///dev/zero", "/dev/zero: not a regular file, so not an imported ontology file"),
    ("file:///nonexistent/x.owl", "no such imported ontology file"),
    ("http://127.0.0.1:9/onto.owl", "from the network, which afford check does not fetch unless given "
                                    "--allow-network"),
    ("ftp://example.org/x.owl", "which is neither a local file (file:) nor on the network"),
])
def test_check_imports_only_local_regular_files_without_the_network_flag(tmp_path, target, message):
    started = time.perf_counter()
    assert one_line_error(*afford("check", "--ontology", _importing(tmp_path, target)), message)
    assert time.perf_counter() - started < 60


def test_an_import_is_checked_as_the_ontology_is(tmp_path):
    laughs = textwrap.dedent("""\
        <?xml version="1.0"?>
        <!DOCTYPE rdf:RDF [<!ENTITY a "x"><!ENTITY b "&a;&a;&a;&a;&a;&a;&a;&a;&a;&a;">]>
        <rdf:RDF xmlns:rdf="http://www.w3.org/1999/02/22-rdf-syntax-ns#" xmlns:owl="http://www.w3.org/2002/07/owl#">
        <owl:Ontology rdf:about="urn:laughs"/></rdf:RDF>""")
    (tmp_path / "laughs.owl").write_text(laughs)
    path = _importing(tmp_path, (tmp_path / "laughs.owl").as_uri())
    assert one_line_error(*afford("check", "--ontology", path), "declares the DTD entity 'b'")


def test_check_reasons_over_a_local_import(tmp_path):
    (tmp_path / "extra.owl").write_text(textwrap.dedent(f"""\
        <?xml version="1.0"?>
        <rdf:RDF xmlns:rdf="http://www.w3.org/1999/02/22-rdf-syntax-ns#" xmlns:owl="http://www.w3.org/2002/07/owl#"
                 xmlns:rdfs="http://www.w3.org/2000/01/rdf-schema#">
        <owl:Ontology rdf:about="urn:extra"/>
        <owl:Class rdf:about="urn:extra#Nothing2"><owl:disjointWith rdf:resource="{AFF.Action}"/>
          <rdfs:subClassOf rdf:resource="{AFF.push}"/></owl:Class></rdf:RDF>"""))
    code, out, err = afford("check", "--ontology", _importing(tmp_path, (tmp_path / "extra.owl").as_uri()))
    assert code == 1 and "unsatisfiable classes: Nothing2" in out and err == ""  # the import was reasoned over


# ---------------------------------------------------------------- 3. threads

THREADS = textwrap.dedent("""\
    import hashlib, json, os, sys, threading
    sys.setswitchinterval(1e-5)  # switch threads often, to meet any race
    from reasoner.affordance_graph import full_graph
    from reasoner.analysis import analyse_all
    from reasoner.result_formats import sparql_text
    from reasoner.knowledge import load_knowledge_base
    from reasoner.scene import read_scene

    QUERY = open("queries/examples/why_denied.rq").read()

    def work(index):
        kb = load_knowledge_base(cache=index != 0)  # one thread parses the ontology, the others read the cache
        scene = read_scene(f"scenes/scene{index % 3 + 1}.{'ttl' if index == 3 else 'json'}")
        analyses = [a.to_dict() for a in analyse_all(kb, scene)]
        rows = sparql_text(QUERY, full_graph(kb, scene), "q") if index == 1 else ""
        return hashlib.sha256(json.dumps([[a.id for a in kb.actions], analyses, rows]).encode()).hexdigest()

    count = int(sys.argv[1])
    if count == 1:
        print(json.dumps([work(index) for index in range(6)]))
        sys.exit()
    results, errors = {}, []
    def run(index):
        try:
            results[index] = work(index % 6)
        except BaseException as error:
            errors.append(f"{type(error).__name__}: {error}")
    threads = [threading.Thread(target=run, args=(index,)) for index in range(count)]
    for thread in threads:
        thread.start()
    for thread in threads:
        thread.join()
    print(json.dumps({"errors": errors, "results": [results.get(index) for index in range(count)]}))
""")


def test_many_threads_in_fresh_processes_give_what_one_thread_gives(tmp_path):
    env = {**os.environ, "XDG_CACHE_HOME": str(tmp_path / "cache")}

    def run(count):
        done = subprocess.run([sys.executable, "-c", THREADS, str(count)], capture_output=True, text=True, cwd=ROOT,
                              env=env, timeout=600)
        assert done.returncode == 0, done.stderr[-2000:]
        return json.loads(done.stdout)

    alone = run(1)
    for _ in range(3):  # fresh processes: the shared queries are prepared while the threads race
        found = run(8)
        assert found["errors"] == []
        assert found["results"] == [alone[index % 6] for index in range(8)]


def test_the_shared_queries_are_evaluated_by_one_thread_at_a_time(monkeypatch):
    # rdflib keeps an evaluation's context on the prepared query's expressions (Expr.eval sets self.ctx)
    import threading

    from rdflib.plugins.sparql import parserutils

    from reasoner import queries

    inside, overlaps, original = {}, [], parserutils.Expr.eval

    def watched(self, ctx={}):
        me = threading.get_ident()
        if inside.setdefault(id(self), me) != me:
            overlaps.append(self)
        try:
            time.sleep(0)
            return original(self, ctx)
        finally:
            if inside.get(id(self)) == me:
                del inside[id(self)]

    monkeypatch.setattr(parserutils.Expr, "eval", watched)
    graph = knowledge.parse_ontology(Path(DEFAULT_ONTOLOGY))
    threads = [threading.Thread(target=lambda: [queries.run("actions", graph) for _ in range(3)]) for _ in range(4)]
    for thread in threads:
        thread.start()
    for thread in threads:
        thread.join()
    assert overlaps == []


# ---------------------------------------------------------------- 4. the ontology's invariants

def _binding_override(graph, action, role, kind):
    restriction, binding = BNode(), AFF[f"{action}_{role}_override"]
    for triple in ((AFF[action], RDFS.subClassOf, restriction), (restriction, RDF.type, OWL.Restriction),
                   (restriction, OWL.onProperty, AFF.hasRoleBinding), (restriction, OWL.hasValue, binding),
                   (binding, AFF.bindsRole, AFF[role]), (binding, AFF.bindingKind, AFF[kind])):
        graph.add(triple)


def _remove_layer(graph, action, prop):
    for restriction in list(graph.objects(AFF[action], RDFS.subClassOf)):
        if graph.value(restriction, OWL.onProperty) == prop:
            graph.remove((AFF[action], RDFS.subClassOf, restriction))


def _main_renamed(graph, action, role):
    """The action's rows and steps with ``role`` where they name the main."""
    rows = list(graph.objects(AFF[f"{action}_sec"], AFF.hasRow))
    steps = [graph.value(r, OWL.hasValue) for r in graph.objects(AFF[action], RDFS.subClassOf)
             if graph.value(r, OWL.onProperty) == AFF.hasPrimitiveStep]
    for node in rows + steps:
        for prop in (AFF.firstRole, AFF.secondRole, AFF.targetRole):
            if (node, prop, AFF.main) in graph:
                graph.set((node, prop, role))


BROKEN_INVARIANTS = [
    (lambda g: _binding_override(g, "push", "main", "enumerated"),
     "action push: role main must be bound by selected"),
    (lambda g: _binding_override(g, "push", "hand", "enumerated"), "action push: role hand must be bound by the_hand"),
    (lambda g: _remove_layer(g, "push", AFF.hasEventChain), "action push has no event chain (layer 1 missing)"),
    (lambda g: g.remove((AFF.push, RDFS.subClassOf, AFF.HandMainSupportAction)),
     "class push has an event chain but is no subclass of aff:Action"),
    (lambda g: g.set((AFF.push_hand_main, AFF.firstRole, URIRef("https://example.org/roles#hand"))),
     "is named hand, like the reasoner's fixed role aff:hand"),
    (lambda g: g.set((AFF.push_hand_main, AFF.firstRole, Literal("hand"))), "the firstRole must be a role (an IRI"),
    (lambda g: g.set((AFF.main_default_binding, AFF.bindingKind, Literal("selected"))), "binding kind 'selected'"),
    (lambda g: g.set((AFF.push_step_1, AFF.stepIndex, Literal(True))), "stepIndex of push_step_1 must be a whole "
                                                                       "number, got true"),
    (lambda g: g.set((AFF.push_step_1, AFF.stepIndex, Literal("1"))), "must be a whole number, got 1"),
    (lambda g: g.set((AFF.pre_contact, AFF.offsetMetres, Literal(True))), "offsetMetres of pre_contact must be a "
                                                                          "finite number, got true"),
    (lambda g: g.set((AFF.pre_contact, AFF.offsetDirection, AFF.approach)),
     "offsetDirection of transform pre_contact must be a text literal, got an IRI"),
    (lambda g: g.add((AFF.push, AFF.approachFrom, Literal("side", datatype=URIRef("http://www.w3.org/2001/XMLSchema#date")))), "must be a text literal"),
    (lambda g: g.set((AFF.push, RDFS.label, AFF.push)), "the label of action push must be a text literal"),
    (lambda g: _main_renamed(g, "push", AFF.secondary), "neither its event chain nor its primitives name the role "
                                                         "main"),
    (lambda g: g.add((AFF.push, AFF.approachFrom, Literal("be\nlow"))), "push approaches from be\\nlow, side"),
]


@pytest.mark.parametrize("edit, message", BROKEN_INVARIANTS, ids=[m[:60] for _, m in BROKEN_INVARIANTS])
def test_an_ontology_breaking_an_invariant_is_refused_in_one_line(tmp_path, edit, message):
    graph = shipped_graph()
    edit(graph)
    path = written(graph, tmp_path / "broken.owl")
    with pytest.raises(OntologyError) as error:
        load_knowledge_base(path, cache=False)
    assert message in str(error.value) and "\n" not in str(error.value)


@pytest.mark.parametrize("command", ["table2", "check"])
def test_table2_and_check_report_the_same_problem(tmp_path, command):
    graph = shipped_graph()
    _binding_override(graph, "push", "main", "enumerated")
    path = written(graph, tmp_path / "broken.owl")
    assert one_line_error(*afford(command, "--ontology", path), "action push: role main must be bound by selected")


TURTLE_HEAD = """@prefix aff: <https://w3id.org/manipulation-affordances/ontology#> .
@prefix rdfs: <http://www.w3.org/2000/01/rdf-schema#> .
@prefix xsd: <http://www.w3.org/2001/XMLSchema#> .
@prefix : <urn:test#> .
:table a aff:SceneObject .
"""


@pytest.mark.parametrize("text, message", [
    (":s a aff:Scene ; aff:sceneName 5 .", "the scene has aff:sceneName '5', a literal of type integer"),
    (":s a aff:Scene ; aff:sceneName :x .", "the scene has aff:sceneName 'urn:test#x', an IRI"),
    (":cup a aff:SceneObject ; rdfs:label aff:cup .", "object 'cup' has rdfs:label"),
    (':cup a aff:SceneObject ; aff:objectId "x"^^xsd:date .', "aff:objectId 'x', a literal of type date"),
    (':cup a aff:SceneObject ; aff:objectId "x"@en .', "a literal with a language tag"),
    (":cup a aff:SceneObject ; rdfs:comment 3.5 .", "rdfs:comment '3.5', a literal of type decimal"),
])
def test_a_turtle_scene_value_of_the_wrong_kind_is_refused(tmp_path, text, message):
    path = tmp_path / "scene.ttl"
    path.write_text(TURTLE_HEAD + text, encoding="utf-8")
    with pytest.raises(SceneError) as error:
        read_scene(path)
    assert message in str(error.value) and "\n" not in str(error.value)


# ---------------------------------------------------------------- 5. the cache

@pytest.fixture
def cache(tmp_path, monkeypatch):
    monkeypatch.setenv("XDG_CACHE_HOME", str(tmp_path))
    load_knowledge_base()  # writes the entry
    entry, = (tmp_path / "affordances").glob("actions-*.json")
    return entry


def _edited(entry: Path, edit, keep_digest: bool) -> None:
    data = json.loads(entry.read_text(encoding="utf-8"))
    edit(data["actions"])
    if not keep_digest:  # as an editor who knows the format would
        key = entry.name.split("-")[2].split(".")[0]
        full = knowledge._cache_key(Path(DEFAULT_ONTOLOGY))
        assert full.startswith(key)
        data["digest"] = knowledge._content_digest(full, data["actions"])
    entry.write_text(json.dumps(data), encoding="utf-8")


def _push(actions):
    return next(action for action in actions if action["id"] == "push")


CACHE_EDITS = [
    (lambda actions: _push(actions)["topologies"].append(3), True, "a push permitting topology 3, digest kept"),
    (lambda actions: _push(actions)["rows"][0].update(relations=[]), True, "a row without relations, digest kept"),
    (lambda actions: _push(actions)["rows"][0].update(relations=[]), False, "a row without relations, digest new"),
    (lambda actions: _push(actions)["bindings"][0].update(kind="enumerated"), False, "main rebound, digest new"),
    (lambda actions: _push(actions)["steps"][0].update(index=True), False, "index true, digest new"),
    (lambda actions: _push(actions)["topologies"].append(7), False, "topology 7, digest new"),
]


@pytest.mark.parametrize("edit, keep, name", CACHE_EDITS, ids=[name for *_, name in CACHE_EDITS])
def test_an_edited_cache_entry_is_read_afresh(cache, monkeypatch, edit, keep, name):
    fresh = load_knowledge_base(cache=False)
    _edited(cache, edit, keep)
    kb = load_knowledge_base()
    assert kb.actions == fresh.actions
    scene = read_scene(SCENES / "scene2.json")
    assert analyse(kb, scene, "apple").to_dict() == analyse(fresh, scene, "apple").to_dict()


def test_table2_analyze_and_export_survive_an_edited_cache_entry(cache):
    _edited(cache, lambda actions: _push(actions)["rows"][0].update(relations=[]), True)
    env = {**os.environ, "XDG_CACHE_HOME": str(cache.parent.parent)}
    code, out, err = afford("table2", env=env)
    assert code == 0 and "145 of 145 cells agree" in out and err == ""
    assert afford("analyze", SCENES / "scene1.json", "--main", "cup", env=env)[0] == 0


def test_the_cache_is_written_through_a_file_of_its_own_never_a_link(cache, tmp_path):
    victim = tmp_path / "victim.txt"
    victim.write_text("keep me")
    predictable = cache.with_suffix(f".{os.getpid()}.tmp")  # the name the writer used to use
    predictable.symlink_to(victim)
    cache.unlink()
    fresh = load_knowledge_base()  # reads afresh and writes the entry
    assert victim.read_text() == "keep me" and cache.is_file() and not cache.is_symlink()
    assert sorted(p.name for p in cache.parent.iterdir()) == sorted([cache.name, predictable.name])
    assert load_knowledge_base().actions == fresh.actions


def test_a_cache_entry_that_is_a_fifo_or_too_large_is_read_afresh(cache, monkeypatch):
    fresh = load_knowledge_base(cache=False)
    cache.unlink()
    os.mkfifo(cache)
    monkeypatch.setattr(knowledge, "_write_cache", lambda *_: None)
    assert load_knowledge_base().actions == fresh.actions  # and does not block
    cache.unlink()
    cache.write_text(" " * 100)
    monkeypatch.setattr(knowledge, "MAX_CACHE_BYTES", 10)
    assert load_knowledge_base().actions == fresh.actions


# ---------------------------------------------------------------- 6. the README's promises

def test_a_json_scene_giving_a_key_twice_is_refused(tmp_path):
    path = tmp_path / "twice.json"
    path.write_text('{"name": "a", "objects": [{"id": "table"}], "name": "b"}')
    with pytest.raises(SceneError, match="not valid JSON [(]the key 'name' is given twice in one object[)]"):
        read_scene(path)


@pytest.mark.parametrize("char", ["\u2028", "\u2029", "\x85", "\u202e", "\x1b", "\t"])
def test_a_scene_name_holds_no_line_separator_or_other_unprintable_character(char):
    with pytest.raises(SceneError, match="a name is one line of printable text"):
        make_scene(f"a{char}b", [SceneObject("table")])


def test_every_label_make_scene_takes_is_read_back_from_the_json_perceive_writes(tmp_path):
    # perceive builds its scene with make_scene and writes scene_to_dict as JSON; analyze reads it with read_scene
    characters = [chr(c) for c in (*range(0x00, 0xA0), 0x2028, 0x2029, 0xFEFF, 0xFFFE, 0xFFFF, 0xD800, 0x10FFFF)]
    for char in characters:
        try:
            scene = make_scene("labels", [SceneObject("table"), SceneObject("cup", f"a{char}b", "table")])
        except SceneError:
            continue
        path = tmp_path / "labels.json"
        path.write_text(json.dumps(scene_to_dict(scene), indent=2), encoding="utf-8")
        assert read_scene(path) == scene, repr(char)


def test_a_selection_error_lists_a_few_objects_not_all(kb):
    scene = build_scene({"table": None, **{f"box_{i}": "table" for i in range(100_000)}})
    with pytest.raises(SelectionError) as error:
        analyse(kb, scene, "mug")
    assert len(str(error.value)) < 400 and "and 99,991 more" in str(error.value)


def test_a_scene_built_directly_without_make_scene_is_a_scene_error(kb):
    table, cup = SceneObject("table"), SceneObject("cup", on="table")
    with pytest.raises(SceneError, match="has no hand; build scenes with reasoner.scene.make_scene"):
        analyse(kb, Scene("direct", (table, cup), frozenset({("cup", "table")})), "cup")
    hand = SceneObject("hand", hand=True)
    with pytest.raises(SceneError, match="hold every support, such as"):
        analyse(kb, Scene("direct", (table, cup, hand), frozenset()), "cup")
    with pytest.raises(SceneError, match="rests on 'shelf', which is not an object"):
        analyse(kb, Scene("direct", (table, SceneObject("cup", on="shelf"), hand), frozenset()), "cup")
    with pytest.raises(SceneError, match="must be a tuple"):
        analyse(kb, Scene("direct", [table, cup, hand], frozenset({("cup", "table")})), "cup")
    scene = Scene("direct", (table, cup, hand), frozenset({("cup", "table")}))
    assert analyse(kb, scene, "cup").verdict("push") == "permitted"


def test_a_scene_replaced_from_a_checked_one_is_checked_again(kb):
    # make_scene's scenes skip check_scene; a copy changed by dataclasses.replace has not passed make_scene
    scene = build_scene({"table": None, "cup": "table"})
    assert analyse(kb, scene, "cup").verdict("push") == "permitted"
    with pytest.raises(SceneError, match="hold every support, such as"):
        analyse(kb, dataclasses.replace(scene, touching=frozenset()), "cup")


def test_ctrl_c_ends_afford_with_one_line_and_exit_130(tmp_path):
    path = tmp_path / "slow.rq"
    path.write_text("SELECT (COUNT(*) AS ?n) WHERE { ?a ?b ?c . ?d ?e ?f . ?g ?h ?i }")
    for wait in (0.5, 6.0):  # while it starts, and while the query runs
        process = subprocess.Popen([sys.executable, "-m", "reasoner.cli", "sparql", str(SCENES / "scene1.json"),
                                    str(path)], stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True, cwd=ROOT)
        time.sleep(wait)
        process.send_signal(signal.SIGINT)
        out, err = process.communicate(timeout=60)
        assert process.returncode == 130 and err == "afford: interrupted\n" and out == ""


def test_export_and_sparql_print_the_same_text_on_every_run(tmp_path):
    query = tmp_path / "blank.rq"
    query.write_text("PREFIX rdfs: <http://www.w3.org/2000/01/rdf-schema#>\n"
                     "SELECT ?c ?r WHERE { ?c rdfs:subClassOf ?r FILTER(isBlank(?r)) } ORDER BY ?c LIMIT 20")
    construct = tmp_path / "construct.rq"
    construct.write_text("PREFIX aff: <https://w3id.org/manipulation-affordances/ontology#>\n"
                         "CONSTRUCT { _:x aff:about ?a } WHERE { ?a a aff:Affordance } LIMIT 5")
    runs = [["export", SCENES / "scene2.json", "--format", "turtle"], ["export", SCENES / "scene2.json", "--format",
                                                                      "xml"],
            ["sparql", SCENES / "scene2.json", query], ["sparql", SCENES / "scene2.json", construct]]
    for args in runs:
        outputs = set()
        for seed in ("1", "2"):
            code, out, err = afford(*args, env={**os.environ, "PYTHONHASHSEED": seed})
            assert code == 0 and err == ""
            outputs.add(out)
        assert len(outputs) == 1, args[:2]
    assert "_:b1" in out or "[]" in out


def test_an_error_message_is_one_line_whatever_it_quotes():
    from reasoner.errors import AffordanceError, one_line

    assert str(AffordanceError("a\nb\u2028c\td")) == "a\\nb\\u2028c\\td"
    assert one_line("plain text, é ☃") == "plain text, é ☃"
    with pytest.raises(QueryError) as error:
        raise QueryError("x\ry")
    assert "\r" not in str(error.value)
