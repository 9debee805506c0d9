"""The explicit consistency check of the ontology: owlready2 loads it and HermiT (Java) reasons over it.
Never on the analysis path: only ``afford check`` and the tests import this module."""

from __future__ import annotations

import io
from contextlib import redirect_stderr
from dataclasses import dataclass
from pathlib import Path

from .errors import OntologyError
from .inputs import first_line
from .knowledge import load_knowledge_base


@dataclass(frozen=True)
class ConsistencyReport:
    """HermiT's verdict on an ontology: consistent or not, the unsatisfiable classes, how many classes it read."""

    source: str
    consistent: bool
    unsatisfiable: tuple[str, ...]
    classes: int

    @property
    def sound(self) -> bool:
        """Consistent, with no unsatisfiable class: what ``afford check`` exits 0 for."""
        return self.consistent and not self.unsatisfiable

    def __str__(self) -> str:
        if not self.consistent:
            return f"{self.source}: INCONSISTENT (HermiT)"
        if self.unsatisfiable:
            return f"{self.source}: consistent, but unsatisfiable classes: {', '.join(self.unsatisfiable)}"
        return f"{self.source}: consistent (HermiT), {self.classes} classes, none unsatisfiable"


def check_consistency(path: str | Path | None = None) -> ConsistencyReport:
    """Load an ontology into its own owlready2 World and run HermiT on it; raise OntologyError if it cannot load."""
    import owlready2  # imported here: only this check needs owlready2 and Java

    # an OWL file in RDF/XML that defines actions, or OntologyError (cached by content)
    path = Path(load_knowledge_base(path).source)
    world = owlready2.World()
    try:
        with redirect_stderr(io.StringIO()):  # owlready2 prints the traceback of an import it cannot parse
            ontology = world.get_ontology(path.resolve().as_uri()).load()
    except Exception as error:  # owlready2 raises many parser-specific types
        raise OntologyError(f"{path}: owlready2 cannot load it ({_reason(error)})") from None
    try:
        with ontology:
            owlready2.sync_reasoner_hermit(world, infer_property_values=False, debug=0)
    except owlready2.OwlReadyInconsistentOntologyError:
        return ConsistencyReport(str(path), False, (), len(list(ontology.classes())))
    except FileNotFoundError:
        raise OntologyError("HermiT needs Java, and no 'java' is on the PATH") from None
    unsatisfiable = tuple(sorted(str(c.name) for c in world.inconsistent_classes() if c is not owlready2.Nothing))
    return ConsistencyReport(str(path), True, unsatisfiable, len(list(ontology.classes())))


def _reason(error: Exception) -> str:
    """owlready2's reason for not loading a file, on one line: the innermost text of its arguments, which nest
    as ("error", ("RDF/XML parsing error in file ...",)) for a file it imports."""
    reason = error.args
    while isinstance(reason, tuple) and reason:
        reason = reason[-1]
    return first_line(reason if isinstance(reason, str) else error)
