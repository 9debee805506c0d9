"""The ontology's namespace and the few vocabulary terms the code names (structure, never action knowledge)."""

import re

from rdflib import Namespace

ONTOLOGY_IRI = "https://w3id.org/manipulation-affordances/ontology"
AFF = Namespace(ONTOLOGY_IRI + "#")
# The names of scene objects and of actions: letters, digits, '_', '-' and '.', starting with a letter or '_'.
NAME_PATTERN = re.compile(r"[A-Za-z_][A-Za-z0-9_.-]*\Z")
NAME_RULE = "use letters, digits, '_', '-', '.', starting with a letter or '_'"


def local_name(iri: str) -> str:
    """Return the part of an IRI after its last '#' or '/': the id the project uses for actions and roles."""
    text = str(iri)
    for separator in ("#", "/"):
        if separator in text:
            text = text.rsplit(separator, 1)[1]
    return text
