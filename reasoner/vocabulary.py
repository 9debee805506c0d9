"""The ontology's namespace and the few terms of its vocabulary that the code names: structure, never action
knowledge. Every module of the reasoner (and the plug-ins) takes these names from here, so the loader and the rules
that use them import downwards only."""

import re

from rdflib import Namespace

ONTOLOGY_IRI = "https://w3id.org/manipulation-affordances/ontology"
AFF = Namespace(ONTOLOGY_IRI + "#")
# The names of scene objects and of actions: letters, digits, '_', '-' and '.', starting with a letter or '_'.
NAME_PATTERN = re.compile(r"[A-Za-z_][A-Za-z0-9_.-]*\Z")
NAME_RULE = "use letters, digits, '_', '-', '.', starting with a letter or '_'"

#: The touching relations of a semantic event chain: touching, not touching, absent (aff:symbol of each relation).
RELATION_SYMBOLS = ("T", "N", "A")

#: The verdicts on an action (aff:permitted, aff:denied, aff:needs_knowledge).
PERMITTED, DENIED, NEEDS_KNOWLEDGE = "permitted", "denied", "needs_knowledge"

#: The graphs of the paper's Fig. 4 (aff:topologyNumber), as queries/topology.rq tells them apart.
TOPOLOGY_TYPES = (1, 2, 3)

#: The binding kinds (aff:BindingKind) the rules implement, with the rank that orders their binding: the hand and
#: the given selection first, then what derives from them, then what is tried over the scene, so that every tried
#: candidate is checked against all the roles bound before it (reasoner.bindings.binding_order).
BINDING_KINDS = {"the_hand": 0, "selected": 1, "created_by_action": 1, "support_of": 2, "resting_on": 3,
                 "enumerated": 4}
#: Binding kinds derived from the role named by aff:relativeTo.
RELATIVE_KINDS = ("support_of", "resting_on")
#: Binding kinds whose roles must be objects of their own (docs/reasoning.md, "Distinct objects").
INDEPENDENT_KINDS = ("the_hand", "selected", "enumerated")
#: The two roles the reasoner's interface fixes: the main object is the one selected, the hand the scene's.
FIXED_KINDS = {"main": "selected", "hand": "the_hand"}

#: Where the hand comes from when a move is grounded (an action's aff:approachFrom); the first is the default.
APPROACHES = ("above", "side")
#: Where a move's transform T goes (its aff:offsetDirection): to the object, back along the approach direction, up,
#: or on through the object.
OFFSET_DIRECTIONS = ("object", "approach", "up", "push")

#: What a knowledge precondition comes to for a binding (docs/knowledge.md): entailed, its negation entailed, neither.
HOLDS, FAILS, UNKNOWN = "holds", "fails", "unknown"
#: The probe target that stands for every object nothing is stated about (no object id can spell it): HermiT knows
#: the same of each such object, so one individual answers for all of them, and an R value y probe is asked only
#: for the objects knowledge is stated about or that a fact names (a scene of n objects asks far fewer than n).
ANY_OBJECT = "*"


def local_name(iri: str) -> str:
    """Return the part of an IRI after its last '#' or '/': the id the project uses for actions and roles."""
    text = str(iri)
    for separator in ("#", "/"):
        if separator in text:
            text = text.rsplit(separator, 1)[1]
    return text
