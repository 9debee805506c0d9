"""The action definitions as the reasoner holds them after reading the ontology: plain frozen values."""

from __future__ import annotations

from dataclasses import dataclass


@dataclass(frozen=True)
class EventChainRow:
    """One row of a semantic event chain: the touching relation of two roles (``"T"``, ``"N"``, ``"A"``) per
    keyframe."""

    first: str
    second: str
    relations: tuple[str, ...]

    @property
    def precondition(self) -> str:
        """The relation at keyframe 0, which must hold in the scene before the action starts."""
        return self.relations[0]


@dataclass(frozen=True)
class Transform:
    """The kind of transform T of a move(object, T): its translation is ``offset`` metres along ``direction``."""

    name: str
    direction: str
    offset: float


@dataclass(frozen=True)
class PrimitiveStep:
    """One movement primitive of an action, at position ``index`` (from 1), acting on the object bound to ``role``."""

    index: int
    name: str
    role: str | None
    transform: Transform | None
    iri: str = ""


@dataclass(frozen=True)
class RoleBinding:
    """How ``role`` is bound to a scene object: ``kind`` is a binding kind id, ``relative_to`` a role or None."""

    role: str
    kind: str
    relative_to: str | None


@dataclass(frozen=True)
class ActionDefinition:
    """An action of the ontology with its three layers and the bindings of the roles its event chain names."""

    id: str
    label: str
    paper_name: str
    comment: str
    category: str
    rows: tuple[EventChainRow, ...]
    topologies: frozenset[int]
    steps: tuple[PrimitiveStep, ...]
    bindings: tuple[RoleBinding, ...]
    knowledge: str | None
    iri: str = ""
    approach: str = "above"
