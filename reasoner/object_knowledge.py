"""Object knowledge (docs/knowledge.md): the categories and facts a scene states about its objects, classified by
HermiT against the ontology's knowledge module, and the knowledge preconditions of the actions that touching alone
cannot decide, each holding, failing or unknown for a binding (an open world: an unknown fact is not a false one).

Three steps, each cached: the ontology's knowledge layer (its categories, object relations, preconditions and the
module HermiT reasons with) is read once per knowledge base; a scene's knowledge is resolved against it (category
names and relations checked, labels taken as categories when asked); and the classification
(reasoner/classification.py: HermiT asked, for each object, each requirement the preconditions can ask of it, once
per shape of the scene's knowledge) is kept on disk by the SHA-256 of the module and of the scene's knowledge, so
that an analysis whose knowledge did not change starts no Java. Touching does not enter the classification
(docs/knowledge.md, "Only knowledge").
"""

from __future__ import annotations

import hashlib
import json
import re
from dataclasses import dataclass
from functools import lru_cache
from itertools import count
from pathlib import Path
from typing import Iterator

from rdflib import BNode, Graph, URIRef
from rdflib.namespace import OWL, RDF, RDFS

from . import queries
from .cache_files import cache_root, read_entry, write_entry
from .errors import OntologyError, SceneError
from .knowledge import KnowledgeBase
from .scene import Fact, Scene, scene_namespace
from .vocabulary import AFF, ANY_OBJECT, FAILS, HOLDS, UNKNOWN

#: {role} in a reason template; {{ and }} stand for braces (docs/knowledge.md, "Template syntax").
TEMPLATE_PART = re.compile(r"\{\{|\}\}|\{([a-z_][a-z0-9_]*)\}|([{}])")
#: The version of the classification cache's entries.
CACHE_VERSION = 3


@dataclass(frozen=True)
class Precondition:
    """One knowledge precondition of an action: the ``role`` whose object it is about, and what it requires of it:
    the category ``category``, or the ``relation`` to the object bound to ``towards_role`` or to some object of
    ``towards_category`` (IRIs); ``negated`` turns it round; the reasons in words, templates over role names."""

    iri: str
    action: str
    role: str
    category: str | None
    relation: str | None
    towards_role: str | None
    towards_category: str | None
    negated: bool
    if_holds: str
    if_fails: str
    if_unknown: str

    def probe(self, bindings: dict[str, str]) -> tuple[str, ...] | None:
        """The requirement asked of the bound object as a probe key, or None when the role it points to is unbound."""
        if self.category is not None:
            return ("is", self.category)
        if self.towards_category is not None:
            return ("some", self.relation, self.towards_category)
        target = bindings.get(self.towards_role)
        return None if target is None else ("value", self.relation, target)


@dataclass(frozen=True, eq=False)
class KnowledgeLayer:
    """The ontology's knowledge layer: categories by name (label and local name) with their IRIs, object relations
    by local name with their IRI and whether they imply touching, the preconditions of each action (by id), the
    knowledge module (N-Triples) and its digest."""

    categories: dict
    relations: dict
    preconditions: dict
    module: str
    digest: str


@dataclass(frozen=True, eq=False)
class SceneKnowledge:
    """A scene's knowledge decided: the layer, each object's outcome per probe (``holds`` or ``fails``; a probe
    absent is unknown), and notes on what was assumed (labels taken as categories)."""

    layer: KnowledgeLayer
    outcomes: dict
    notes: tuple[str, ...]
    probed: frozenset = frozenset()  # the objects asked about as R value y targets; the others are ANY_OBJECT

    def judge(self, action: str, bindings: dict[str, str]) -> list[tuple[str, str]] | None:
        """Each knowledge precondition of ``action`` under ``bindings`` as (outcome, reason in words), or None when
        the ontology gives the action none."""
        found = self.layer.preconditions.get(action)
        if not found:
            return None
        judged = []
        for precondition in found:
            subject = bindings.get(precondition.role)
            key = precondition.probe(bindings)
            if key is not None and key[0] == "value" and key[2] not in self.probed:
                key = (*key[:2], ANY_OBJECT)
            outcome = UNKNOWN if subject is None or key is None else self.outcomes.get(subject, {}).get(key, UNKNOWN)
            if precondition.negated and outcome != UNKNOWN:
                outcome = FAILS if outcome == HOLDS else HOLDS
            template = {HOLDS: precondition.if_holds, FAILS: precondition.if_fails,
                        UNKNOWN: precondition.if_unknown}[outcome]
            judged.append((outcome, fill(template, bindings)))
        return judged


def fill(template: str, bindings: dict[str, str]) -> str:
    """A reason template with each {role} replaced by the id of the object bound to it (unbound: the role's name)."""
    return TEMPLATE_PART.sub(lambda m: "{" if m.group(0) == "{{" else "}" if m.group(0) == "}}"
                             else bindings.get(m.group(1), m.group(1).replace("_", " ")), template)


@lru_cache(maxsize=64)
def has_knowledge(scene: Scene) -> bool:
    """Whether any object of ``scene`` states a category or a fact (cached per scene)."""
    return any(obj.categories or obj.facts for obj in scene.objects)


def scene_knowledge(kb: KnowledgeBase, scene: Scene, categories_from_labels: bool = False) -> SceneKnowledge:
    """The knowledge of ``scene`` decided against ``kb``'s knowledge layer (see the module docstring); SceneError for
    a category or relation the ontology lacks, a fact the layers contradict, or knowledge HermiT finds
    inconsistent; OntologyError for an ontology without a knowledge layer or with a malformed precondition."""
    return _decided(kb, scene, categories_from_labels)


@lru_cache(maxsize=64)
def _decided(kb: KnowledgeBase, scene: Scene, categories_from_labels: bool) -> SceneKnowledge:
    layer = knowledge_layer(kb)
    types, facts, notes, targets, probes = asked(layer, scene, categories_from_labels)
    key = hashlib.sha256(json.dumps([layer.digest, sorted(types.items()), sorted(facts), probes],
                                    ensure_ascii=False).encode("utf-8")).hexdigest()
    cache = _cache_file(key)
    cached = read_entry(cache, key)
    if cached is None:
        from .classification import classify  # imported on a cache miss only: networkx and Java are not needed

        cached = classify(layer, scene, types, facts, probes)
        write_entry(cache, key, cached)
    outcomes = {obj: {tuple(probe): outcome for probe, outcome in pairs} for obj, pairs in cached.items()}
    return SceneKnowledge(layer, outcomes, notes, frozenset(targets))


def asked(layer: KnowledgeLayer, scene: Scene, categories_from_labels: bool = False) -> tuple:
    """What a classification of ``scene`` is asked: its categories {object: IRIs}, its facts, the notes, the
    objects asked about as R value y targets, and the probes (reasoner.classification.classify's input)."""
    types, facts, notes = _resolved(layer, scene, categories_from_labels)
    targets = sorted({obj for obj, iris in types.items() if iris} | {scene.hand}  # the hand is typed aff:Hand
                     | {subject for subject, *_ in facts} | {fact[4] for fact in facts if not fact[3]})
    return types, facts, notes, targets, _probes(layer, targets)


@lru_cache(maxsize=8)
def knowledge_layer(kb: KnowledgeBase) -> KnowledgeLayer:
    """The knowledge layer of ``kb``'s ontology, read with queries/object_categories.rq, object_relations.rq and
    knowledge_preconditions.rq; OntologyError for a precondition that lacks a part or has a bad template."""
    graph = kb.graph
    categories = {}
    for row in queries.run("object_categories", graph):
        iri = str(row.category)
        categories.setdefault(iri.rsplit("#", 1)[-1], iri)
        if row.label is not None:
            categories.setdefault(str(row.label), iri)
    relations = {str(row.relation).rsplit("#", 1)[-1]: (str(row.relation), bool(row.touching))
                 for row in queries.run("object_relations", graph)}
    roles = {action.id: {binding.role for binding in action.bindings} for action in kb.actions}
    preconditions: dict[str, list[Precondition]] = {}
    for row in queries.run("knowledge_preconditions", graph):
        action = str(row.action).rsplit("#", 1)[-1]
        preconditions.setdefault(action, []).append(_precondition(row, action, roles.get(action, set()), kb.source))
    module = knowledge_module(graph)
    text = module.serialize(format="nt")
    text = "".join(sorted(text.splitlines(keepends=True)))
    return KnowledgeLayer(categories, relations, {a: tuple(p) for a, p in preconditions.items()}, text,
                          hashlib.sha256(text.encode("utf-8")).hexdigest())


def _precondition(row, action: str, roles: set[str], source: str) -> Precondition:
    """One row of knowledge_preconditions.rq as a Precondition; OntologyError naming what is wrong with it."""
    name = str(row.precondition)
    local = lambda value: None if value is None else str(value).rsplit("#", 1)[-1]  # noqa: E731
    role, towards = local(row.role), local(row.towardsRole)
    if role is None or (row.category is None) == (row.relation is None) \
            or (row.relation is not None and (towards is None) == (row.towardsCategory is None)):
        raise OntologyError(f"{source}: knowledge precondition {name} needs a role and exactly one of a category "
                            "and a relation (with exactly one of a role and a category it points to)")
    texts = []
    for value in (row.ifHolds, row.ifFails, row.ifUnknown):
        if value is None:
            raise OntologyError(f"{source}: knowledge precondition {name} lacks one of its three reasons")
        for part in TEMPLATE_PART.finditer(str(value)):
            if part.group(2) or (part.group(1) and part.group(1) not in roles):
                raise OntologyError(f"{source}: knowledge precondition {name}: its reason {str(value)!r} has "
                                    f"{part.group(0)!r}, which is no role of {action}")
        texts.append(str(value))
    for needed in (role, towards):
        if needed is not None and needed not in roles:
            raise OntologyError(f"{source}: knowledge precondition {name} is about the role {needed!r}, which "
                                f"{action} does not bind")
    return Precondition(name, action, role, None if row.category is None else str(row.category),
                        None if row.relation is None else str(row.relation), towards,
                        None if row.towardsCategory is None else str(row.towardsCategory),
                        bool(row.negated) if row.negated is not None else False, *texts)


def knowledge_module(graph: Graph) -> Graph:
    """The part of an ontology graph that the knowledge layer reasons with: the categories, the object relations,
    touching and the scene vocabulary, each with the blank nodes (restrictions, lists) it refers to; labels and
    comments left out. The action individuals share no term with it, and HermiT realizes a scene against it in
    seconds where the whole ontology, with its 1,600 individuals of event chains, takes minutes once complement
    classes are asked (docs/knowledge.md)."""
    terms = (set(graph.transitive_subjects(RDFS.subClassOf, AFF.PhysicalObject))
             | set(graph.transitive_subjects(RDFS.subPropertyOf, AFF.touches))
             | set(graph.transitive_subjects(RDFS.subPropertyOf, AFF.objectRelation))
             | {AFF.SceneObject, AFF.Hand, AFF.objectId}
             | set(graph.subjects(RDF.type, AFF.SceneObject)) | set(graph.subjects(RDF.type, OWL.AllDifferent)))
    module = Graph()
    for ontology in graph.subjects(RDF.type, OWL.Ontology):
        module.add((ontology, RDF.type, OWL.Ontology))
    pending, seen = list(terms), set()
    while pending:
        subject = pending.pop()
        if subject in seen:
            continue
        seen.add(subject)
        for p, o in graph.predicate_objects(subject):
            if p not in (RDFS.label, RDFS.comment):
                module.add((subject, p, o))
                if isinstance(o, BNode):
                    pending.append(o)
    return module


def _resolved(layer: KnowledgeLayer, scene: Scene, from_labels: bool):
    """The scene's knowledge with IRIs: {object: sorted category IRIs}, the facts as (subject, negated, relation IRI,
    some, target), and the notes; SceneError for an unknown name or a fact the touching layer contradicts."""
    types, facts, notes = {}, [], []
    hand = scene.hand
    for obj in scene.objects:
        names = list(obj.categories)
        if from_labels and not names and obj.label is not None:
            match = _category(layer, obj.label.strip(), ignore_case=True)
            if match is not None:
                names = [match]
                notes.append(f"{obj.id}: the label {obj.label!r} is taken as its category")
        iris = set()
        for name in names:
            match = _category(layer, name)
            if match is None:
                raise SceneError(f"scene {scene.name!r}: object {obj.id!r} names the category {name!r}, which the "
                                 "ontology lacks (its categories: queries/object_categories.rq)")
            iris.add(layer.categories[match])
        types[obj.id] = sorted(iris)
        for fact in obj.facts:
            facts.append(_resolved_fact(layer, scene, obj.id, fact, hand))
    return types, sorted(facts), tuple(notes)


def _category(layer: KnowledgeLayer, name: str, ignore_case: bool = False) -> str | None:
    """The key of ``layer.categories`` (a label or local name) that ``name`` is, or None."""
    if name in layer.categories:
        return name
    if ignore_case:
        folded = {key.casefold(): key for key in layer.categories}
        return folded.get(name.casefold())
    return None


def _resolved_fact(layer: KnowledgeLayer, scene: Scene, subject: str, fact: Fact, hand: str) -> tuple:
    where = f"scene {scene.name!r}: object {subject!r}"
    if fact.relation not in layer.relations:
        raise SceneError(f"{where} states the relation {fact.relation!r}, which the ontology lacks (its object "
                         f"relations: {', '.join(sorted(layer.relations))})")
    iri, touching = layer.relations[fact.relation]
    if fact.relation == "holds" and subject != hand:
        raise SceneError(f"{where}: only the hand holds things, and {subject!r} is not the scene's hand")
    if fact.some:
        target = _category(layer, fact.target)
        if target is None:
            raise SceneError(f"{where}: fact about some {fact.target!r}, a category the ontology lacks")
        target = layer.categories[target]
    else:
        target = fact.target
        if touching and not fact.negated and (min(subject, target), max(subject, target)) not in scene.touching:
            raise SceneError(f"{where}: {subject} {fact.relation} {target} means they touch, but the scene does not "
                             f"say so; add [{subject!r}, {target!r}] to 'touching'")
    return (subject, fact.negated, iri, fact.some, target)


def _probes(layer: KnowledgeLayer, targets: list[str]) -> list[list[str]]:
    """Every requirement the preconditions can ask, as probe keys (lists, for JSON), with R value y for each of
    ``targets`` (the objects knowledge is stated about or named by a fact) and ANY_OBJECT."""
    found = set()
    for preconditions in layer.preconditions.values():
        for precondition in preconditions:
            if precondition.category is not None:
                found.add(("is", precondition.category))
            elif precondition.towards_category is not None:
                found.add(("some", precondition.relation, precondition.towards_category))
            else:
                found |= {("value", precondition.relation, obj) for obj in (*targets, ANY_OBJECT)}
    return [list(probe) for probe in sorted(found)]


def knowledge_graph(kb: KnowledgeBase, scene: Scene, blank_prefix: str = "") -> Graph:
    """The object knowledge ``scene`` states, as RDF about its objects' IRIs (reasoner.scene.scene_namespace): each
    category an ``rdf:type`` of the ontology's class, each fact in the OWL form that
    reasoner.scene.knowledge_from_graph reads back (docs/knowledge.md, "Turtle"); blank nodes named in order, so that
    the same scene gives the same document (``blank_prefix`` before each name: the store keeps one per graph).
    SceneError for a name the ontology lacks, as :func:`scene_knowledge`."""
    layer = knowledge_layer(kb)
    types, facts, _ = _resolved(layer, scene, False)
    ns = scene_namespace(scene.name)
    graph = Graph()
    for obj in scene.ids:
        for iri in types.get(obj, ()):
            graph.add((ns[obj], RDF.type, URIRef(iri)))
    blanks = (BNode(f"{blank_prefix}knowledge{number}") for number in count())
    for subject, negated, relation, some, target in facts:
        _assert_fact(graph, blanks, ns[subject], negated, URIRef(relation), some,
                     URIRef(target) if some else ns[target])
    return graph


def _assert_fact(graph: Graph, blanks: Iterator[BNode], subject, negated: bool, relation, some: bool,
                 target) -> None:
    """One fact as OWL: an assertion, a someValuesFrom type, or their negations (docs/knowledge.md, Turtle); its
    blank nodes taken from ``blanks``."""
    if some:
        restriction = next(blanks)
        graph.add((restriction, RDF.type, OWL.Restriction))
        graph.add((restriction, OWL.onProperty, relation))
        graph.add((restriction, OWL.someValuesFrom, target))
        if negated:
            complement = next(blanks)
            graph.add((complement, RDF.type, OWL.Class))
            graph.add((complement, OWL.complementOf, restriction))
            restriction = complement
        graph.add((subject, RDF.type, restriction))
    elif negated:
        assertion = next(blanks)
        graph.add((assertion, RDF.type, OWL.NegativePropertyAssertion))
        graph.add((assertion, OWL.sourceIndividual, subject))
        graph.add((assertion, OWL.assertionProperty, relation))
        graph.add((assertion, OWL.targetIndividual, target))
    else:
        graph.add((subject, relation, target))


def _cache_file(key: str) -> Path:
    return cache_root() / f"knowledge-{CACHE_VERSION}-{key[:32]}.json"
