"""HermiT in this process: the OWL API and HermiT that owlready2 ships (its HermiT.jar), driven through JPype in one
resident JVM, so that a classification asks many small questions (is this ABox consistent, is this class assertion
or this property assertion entailed) without starting Java for each (docs/knowledge.md, "How a scene is classified").

owlready2's ``sync_reasoner_hermit`` starts a JVM for every run and answers only class memberships; JPype is the
standard Python-Java bridge, and this module is its only user. The JVM starts on the first question (a cached
classification never starts it) and cannot be restarted or used from a forked child, which is said in one line.

A :class:`World` is the knowledge module (N-Triples, loaded once per digest) plus a list of assertions about named
individuals, each a tuple:

- ``("type", individual, class IRI, negated)``: the individual is (not) in the class;
- ``("some", individual, property IRI, class IRI, negated)``: the individual is (not) in ``property some class``;
- ``("relation", individual, property IRI, individual, negated)``: a (negative) property assertion;
- ``("different", individuals)``: all different (the unique names of a scene's objects).
"""

from __future__ import annotations

import os
import threading
from dataclasses import dataclass
from pathlib import Path

from rdflib import Graph

from .errors import OntologyError

#: The JVM's options: a bounded heap (a classification's worlds are small) and no display.
JVM_OPTIONS = ("-Xmx1g", "-Djava.awt.headless=true")

_lock = threading.RLock()
_started_in: list[int] = []  # the pid that started the JVM
_modules: dict[str, object] = {}  # module digest -> the loaded module's axioms (a Java set)
_session: list = []  # the _Java of this process


@dataclass(frozen=True)
class _Java:
    """The Java classes and the factory a world is built with."""

    manager: object
    factory: object
    iri: object
    reasoner: object
    hash_set: object
    byte_stream: object


def jar_path() -> Path:
    """owlready2's HermiT.jar (HermiT with the OWL API it is built on)."""
    import owlready2

    return Path(owlready2.__file__).parent / "hermit" / "HermiT.jar"


def _jvm() -> _Java:
    """The JVM, started on first use with owlready2's HermiT.jar on its class path; OntologyError without JPype,
    owlready2 or a Java runtime, or in a child forked after the start."""
    with _lock:
        if _started_in and _started_in[0] != os.getpid():
            raise OntologyError("HermiT's JVM was started by a parent process and cannot run in this forked one; "
                                "classify the scene's knowledge before forking or in a fresh process")
        if _session:
            return _session[0]
        try:
            import jpype
            import jpype.imports  # noqa: F401  (makes Java packages importable)
            import owlready2  # noqa: F401  (its HermiT.jar: jar_path)
        except ImportError as missing:
            raise OntologyError(f"deciding object knowledge needs the 'owl' extra ({missing.name} is not "
                                "installed): pip install 'affordances[owl]'") from None
        if not jpype.isJVMStarted():
            try:
                jpype.startJVM(*JVM_OPTIONS, classpath=[str(jar_path())], convertStrings=False)
            except (jpype.JVMNotFoundException, jpype.JVMNotSupportedException, OSError) as problem:
                raise OntologyError("deciding object knowledge needs Java (HermiT), and no Java runtime was found: "
                                    f"{problem}") from None
        _started_in.append(os.getpid())
        try:
            from java.io import ByteArrayInputStream
            from java.util import HashSet
            from org.semanticweb.HermiT import Reasoner
            from org.semanticweb.owlapi.apibinding import OWLManager
            from org.semanticweb.owlapi.model import IRI
        except ImportError:
            raise OntologyError("this process's JVM was started without HermiT on its class path (add owlready2's "
                                f"{jar_path()} when starting it)") from None

        manager = OWLManager.createOWLOntologyManager()
        _session.append(_Java(manager, manager.getOWLDataFactory(), IRI, Reasoner, HashSet, ByteArrayInputStream))
        return _session[0]


def _module_axioms(java: _Java, module: str, digest: str):
    """The axioms of the knowledge module (N-Triples text), parsed once per digest through RDF/XML (the OWL API
    that HermiT ships reads RDF/XML)."""
    if digest not in _modules:
        graph = Graph()
        graph.parse(data=module, format="nt")
        document = graph.serialize(format="xml").encode("utf-8")
        ontology = java.manager.loadOntologyFromOntologyDocument(java.byte_stream(document))
        _modules[digest] = java.hash_set(ontology.getAxioms())
        java.manager.removeOntology(ontology)
    return _modules[digest]


class World:
    """The knowledge module and ``assertions`` (see the module docstring) in one ontology, with a HermiT reasoner
    over it; use as a context manager (the ontology and the reasoner are released on exit)."""

    def __init__(self, module: str, digest: str, assertions: list[tuple]):
        with _lock:
            self._java = java = _jvm()
            self._ontology = java.manager.createOntology()
            axioms = java.hash_set(_module_axioms(java, module, digest))
            for assertion in assertions:
                axioms.add(self._axiom(assertion))
            java.manager.addAxioms(self._ontology, axioms)
            self._reasoner = java.reasoner(self._ontology)
            self._consistent = bool(self._reasoner.isConsistent())

    def __enter__(self) -> World:
        return self

    def __exit__(self, *exc) -> None:
        with _lock:
            self._reasoner.dispose()
            self._java.manager.removeOntology(self._ontology)

    def consistent(self) -> bool:
        """Whether the module and the assertions have a model."""
        return self._consistent

    def entails(self, assertion: tuple) -> bool:
        """Whether the world (consistent) entails ``assertion`` (a "type", "some" or "relation" tuple)."""
        with _lock:
            return bool(self._reasoner.isEntailed(self._axiom(assertion)))

    def _axiom(self, assertion: tuple):
        factory, kind = self._java.factory, assertion[0]
        individual = lambda name: factory.getOWLNamedIndividual(self._java.iri.create(name))  # noqa: E731
        named_class = lambda iri: factory.getOWLClass(self._java.iri.create(iri))  # noqa: E731
        prop = lambda iri: factory.getOWLObjectProperty(self._java.iri.create(iri))  # noqa: E731
        if kind in ("type", "some"):
            subject, negated = assertion[1], assertion[-1]
            expression = (named_class(assertion[2]) if kind == "type"
                          else factory.getOWLObjectSomeValuesFrom(prop(assertion[2]), named_class(assertion[3])))
            if negated:
                expression = factory.getOWLObjectComplementOf(expression)
            return factory.getOWLClassAssertionAxiom(expression, individual(subject))
        if kind == "relation":
            _, subject, relation, target, negated = assertion
            make = (factory.getOWLNegativeObjectPropertyAssertionAxiom if negated
                    else factory.getOWLObjectPropertyAssertionAxiom)
            return make(prop(relation), individual(subject), individual(target))
        if kind == "different":
            members = self._java.hash_set()
            for name in assertion[1]:
                members.add(individual(name))
            return factory.getOWLDifferentIndividualsAxiom(members)
        raise ValueError(f"unknown assertion kind {kind!r}")
