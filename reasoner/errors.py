"""The exceptions the project raises for bad input; each carries a one-line message that names the problem."""


def one_line(message) -> str:
    """``message`` as one line of printable text: a character that is not printable (a line break, a tab, U+2028,
    a control character) is written as its escape, so that a value quoted from a file cannot break the line."""
    text = str(message)
    if text.isprintable():
        return text
    return "".join(char if char.isprintable() else repr(char)[1:-1] for char in text)


class AffordanceError(ValueError):
    """Base class of every bad-input error: the CLI prints its message on one line and exits with code 2. The
    message is made one line here, whatever values it quotes (see :func:`one_line`)."""

    def __init__(self, message="", *args):
        super().__init__(one_line(message), *args)


class SceneError(AffordanceError):
    """A scene file that does not parse or breaks the scene format (unknown field, unknown object, support cycle...)."""


class OntologyError(AffordanceError):
    """An ontology file that is not OWL, or whose action definitions are incomplete or contradictory."""


class SelectionError(AffordanceError):
    """A main, primary or secondary object that is not in the scene, or a selection that makes no sense."""


class QueryError(AffordanceError):
    """A SPARQL query file that does not parse or cannot be run (or runs longer than its time limit)."""


class CloudError(AffordanceError):
    """A point cloud that cannot be used: empty, not finite, too few points, or a name not in the file."""


class OutputError(AffordanceError):
    """A file the command line was asked to write cannot be written."""


class SimulationError(AffordanceError):
    """A simulation scene, robot request or execution that cannot be set up: an unknown shape, objects overlapping at
    the start, a missing mesh file, a pose out of the arm's reach, an action or object the scene lacks."""


class StoreError(AffordanceError):
    """A store of scenes that cannot be used: a folder that is a file or cannot be written, a store another process
    holds, a scene already in it, a graph not in it, an IRI that is no IRI, an endpoint that refuses or answers no
    SPARQL."""
