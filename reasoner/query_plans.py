"""Plans compiled from the algebra of the shipped queries (rdflib's parse of their text), run over an index of a
graph's triples: the scene queries of a new scene without an RDF store, each pattern looked up in the order its
bound variables allow, so that a query bound to one object costs what that object's triples cost.

A plan is a tree of Python functions, one per algebra node, each turning one solution (the variables bound so far, a
dict) into the solutions it extends to; EXISTS and OPTIONAL are evaluated with the solution substituted, as the
SPARQL 1.1 definitions say. Only the algebra the scene queries use is compiled (basic graph patterns, OPTIONAL,
VALUES, FILTER, BIND, EXISTS, IF, BOUND, =, !=, !, &&, ||, DISTINCT, ORDER BY, projection); any other node is a
ValueError when the plan is compiled. The tests compare every compiled query's rows with rdflib's and Oxigraph's.

Terms: an IRI is its text (a ``str``), a literal a :class:`Lit`; the scene triples are made as such by
:data:`PLAN_TERMS` (reasoner.scene.scene_statements), so no RDF library is involved."""

from __future__ import annotations

from collections import defaultdict
from functools import lru_cache
from operator import itemgetter
from typing import Callable, Iterable, Iterator, NamedTuple

from rdflib import BNode, Literal, URIRef, Variable
from rdflib.plugins.sparql.algebra import translateGroupGraphPattern
from rdflib.plugins.sparql.parserutils import CompValue

from .engine import Terms
from .algebra_cache import query_algebra

XSD = "http://www.w3.org/2001/XMLSchema#"
STRING, BOOLEAN, INTEGER = XSD + "string", XSD + "boolean", XSD + "integer"


class Lit(NamedTuple):
    """A literal: its lexical form, datatype IRI (None: a plain string) and language tag (None: none)."""

    value: str
    datatype: str | None = None
    language: str | None = None


TRUE, FALSE = Lit("true", BOOLEAN), Lit("false", BOOLEAN)
#: How the graph builders make terms for a plan (reasoner.engine.Terms): IRIs as text, literals as Lit.
PLAN_TERMS = Terms(str, Lit, lambda n: Lit(str(n), XSD + "positiveInteger"), lambda term: plan_term(term))

Solution = dict
Plan = Callable[["TripleIndex", Solution], Iterator[Solution]]
Expression = Callable[["TripleIndex", Solution], object]


class Var(str):
    """A variable of a compiled pattern, known by its name (a solution's keys are the names)."""


class ExpressionError(Exception):
    """A SPARQL expression error (an unbound variable, a type error): a filter drops the solution, a BIND leaves
    its variable unbound."""


class TripleIndex:
    """The triples of a graph (plan terms) indexed by subject and predicate, and by predicate and object."""

    def __init__(self, triples: Iterable[tuple]) -> None:
        self.by_subject: dict = defaultdict(lambda: defaultdict(dict))  # s -> p -> {o: None}, in the order added
        self.by_object: dict = defaultdict(lambda: defaultdict(dict))  # p -> o -> {s: None}
        for s, p, o in triples:
            self.by_subject[s][p][o] = None
            self.by_object[p][o][s] = None

    def match(self, s, p, o) -> Iterator[tuple]:
        """The triples matching a pattern whose unbound positions are None, each once."""
        if p is None:  # the scene queries always name the predicate; this is the slow general case
            subjects = [s] if s is not None else list(self.by_subject)
            for subject in subjects:
                for predicate, objects in self.by_subject.get(subject, {}).items():
                    if o is None or o in objects:
                        yield from ((subject, predicate, obj) for obj in ([o] if o is not None else objects))
        elif s is not None:
            objects = self.by_subject.get(s, {}).get(p, {})
            if o is None:
                yield from ((s, p, obj) for obj in objects)
            elif o in objects:
                yield s, p, o
        elif o is not None:
            yield from ((subject, p, o) for subject in self.by_object.get(p, {}).get(o, {}))
        else:
            for obj, subjects in self.by_object.get(p, {}).items():
                yield from ((subject, p, obj) for subject in subjects)


def plan_term(term):
    """An rdflib term of a query (IRI, literal) as a plan term."""
    if isinstance(term, URIRef):
        return str(term)
    if isinstance(term, Literal):
        datatype = None if term.datatype is None or str(term.datatype) == STRING else str(term.datatype)
        return Lit(str(term), datatype, term.language)
    raise ValueError(f"a query plan has no form for the term {term!r}")


@lru_cache(maxsize=None)
def compiled(name: str) -> tuple[Plan, tuple[str, ...]]:
    """The plan of the shipped query ``queries/<name>.rq`` and its projected variables, compiled once (its algebra
    parsed once per machine: reasoner.algebra_cache)."""
    algebra = query_algebra(name)
    if algebra.name != "SelectQuery":
        raise ValueError(f"query {name}: only select queries are compiled, not {algebra.name}")
    node = algebra.p
    while node.name == "Distinct":
        node = node.p
    if node.name != "Project":
        raise ValueError(f"query {name}: a select query's algebra ends in its projection, not {node.name}")
    return _pattern(algebra.p), tuple(str(variable) for variable in algebra.PV)


def run_plan(name: str, index: TripleIndex, **bindings) -> list[dict]:
    """The rows of the shipped query ``name`` over ``index``, the given variables bound to plan terms (their values
    substituted, as Oxigraph's substitutions do): one dict per row, an unbound variable absent."""
    return list(compiled(name)[0](index, bindings))


# ---------------------------------------------------------------- patterns

def _pattern(node) -> Plan:
    """The plan of one algebra node of a graph pattern."""
    if node.name == "GroupGraphPatternSub":  # the pattern of an EXISTS, left in parse form by rdflib
        return _pattern(translateGroupGraphPattern(node))
    builder = _PATTERNS.get(node.name)
    if builder is None:
        raise ValueError(f"the query plans do not compile {node.name}")
    return builder(node)


def _bgp(node) -> Plan:
    """A basic graph pattern: at each step the pattern with the most positions bound is looked up next (the order
    worked out once for each set of variables bound on entry)."""
    patterns = [tuple(_slot(term) for term in triple) for triple in node.triples]
    variables = tuple(dict.fromkeys(slot for pattern in patterns for slot in pattern if isinstance(slot, Var)))
    orders: dict[tuple, Plan] = {}

    def run(index: TripleIndex, solution: Solution) -> Iterator[Solution]:
        key = tuple(map(solution.__contains__, variables))  # which variables are bound on entry
        lookups = orders.get(key)
        if lookups is None:
            bound = frozenset(v for v, known in zip(variables, key) if known)
            lookups = orders[key] = _chained([_lookup(step) for step in _lookup_steps(patterns, bound)])
        return lookups(index, solution)

    return run


#: How a position of a pattern is filled at a look-up: a constant, a variable bound before, a variable the look-up
#: binds, or one it binds twice in the same pattern (the two must agree).
CONSTANT, BOUND, NEW, AGAIN = range(4)
_NOTHING: dict = {}


def _lookup_steps(patterns: list[tuple], bound: frozenset) -> list[tuple]:
    """The patterns in the order they are looked up, given the variables ``bound`` on entry; each a tuple of
    (how it is filled, constant or variable) per position."""
    waiting, known, steps = list(patterns), set(bound), []
    while waiting:
        chosen = max(waiting, key=lambda pattern: sum(not isinstance(slot, Var) or slot in known for slot in pattern))
        waiting.remove(chosen)
        step, new = [], set()
        for slot in chosen:
            if not isinstance(slot, Var):
                step.append((CONSTANT, slot))
            elif slot in known:
                step.append((BOUND, slot))
            else:
                step.append((AGAIN if slot in new else NEW, slot))
                new.add(slot)
        known |= new
        steps.append(tuple(step))
    return steps


def _chained(lookups: list[Plan]) -> Plan:
    """The solutions of look-ups done one after the other, each extending the solutions of the one before."""
    if not lookups:
        return lambda index, solution: iter((solution,))
    first, rest = lookups[0], _chained(lookups[1:]) if len(lookups) > 1 else None
    if rest is None:
        return first

    def run(index, solution):
        for found in first(index, solution):
            yield from rest(index, found)

    return run


def _lookup(step: tuple) -> Plan:
    """One pattern's look-up in the index: the common shapes (predicate given, subject or object given or bound)
    read the index directly; any other goes through TripleIndex.match."""
    (how_s, s), (how_p, p), (how_o, o) = step
    if how_p != CONSTANT or AGAIN in (how_s, how_o):
        return lambda index, solution: _matched(index, step, solution)

    def value(how, slot):
        return (lambda solution: slot) if how == CONSTANT else itemgetter(slot)

    if how_s != NEW and how_o != NEW:
        subject, obj = value(how_s, s), value(how_o, o)

        def holds(index, solution):
            if obj(solution) in index.by_subject.get(subject(solution), _NOTHING).get(p, _NOTHING):
                return iter((solution,))
            return iter(())
        return holds
    if how_s != NEW:
        subject = value(how_s, s)

        def objects(index, solution):
            for found in index.by_subject.get(subject(solution), _NOTHING).get(p, _NOTHING):
                yield {**solution, o: found}
        return objects
    if how_o != NEW:
        obj = value(how_o, o)

        def subjects(index, solution):
            for found in index.by_object.get(p, _NOTHING).get(obj(solution), _NOTHING):
                yield {**solution, s: found}
        return subjects

    def pairs(index, solution):
        for found_o, found_s in index.by_object.get(p, _NOTHING).items():
            for subject in found_s:
                yield {**solution, s: subject, o: found_o}
    return pairs


def _matched(index: TripleIndex, step: tuple, solution: Solution) -> Iterator[Solution]:
    """The general look-up of one pattern (a variable predicate, or a variable twice in the pattern)."""
    wanted = [slot if how == CONSTANT else solution[slot] if how == BOUND else None for how, slot in step]
    for triple in index.match(*wanted):
        extended = dict(solution)
        for (how, slot), term in zip(step, triple):
            if how == NEW:
                extended[slot] = term
            elif how == AGAIN and extended[slot] != term:
                break
        else:
            yield extended


def _slot(term):
    """A position of a triple pattern: a variable (a blank node of a query is one too) or a plan term."""
    if isinstance(term, Variable):
        return Var(term)
    if isinstance(term, BNode):
        return Var("_:" + str(term))
    return plan_term(term)


def _join_node(node) -> Plan:
    """A join: the solutions of its second part extending each of the first ones; a values block is taken first, so
    that the patterns beside it are looked up with its values bound (a join's solutions are the same either way)."""
    first, second = _pattern(node.p1), _pattern(node.p2)
    if node.p2.name == "ToMultiSet" and node.p1.name != "ToMultiSet":
        first, second = second, first

    def run(index, solution):
        for left in first(index, solution):
            yield from second(index, left)

    return run


def _left_join(node) -> Plan:
    """OPTIONAL: each solution extended by the optional part where it matches and its filter holds, else kept."""
    first, second = _pattern(node.p1), _pattern(node.p2)
    condition = _expression(node.expr) if node.expr.name != "TrueFilter" else None

    def run(index, solution):
        for left in first(index, solution):
            found = False
            for right in second(index, left):
                if condition is None or _holds(condition, index, right):
                    found = True
                    yield right
            if not found:
                yield left

    return run


def _filter(node) -> Plan:
    inner, condition = _pattern(node.p), _expression(node.expr)

    def run(index, solution):
        return (found for found in inner(index, solution) if _holds(condition, index, found))

    return run


def _extend(node) -> Plan:
    """BIND: the variable bound to the expression's value (left unbound when it is an error)."""
    inner, value, variable = _pattern(node.p), _expression(node.expr), str(node.var)

    def run(index, solution):
        for found in inner(index, solution):
            try:
                result = value(index, found)
            except ExpressionError:
                yield found
                continue
            if variable not in found:
                yield {**found, variable: result}
            elif found[variable] == result:  # bound before, by a substitution: kept where they agree
                yield found

    return run


def _values(node) -> Plan:
    """A values block: each of its rows that agrees with the solution, joined to it."""
    rows = [{str(key): plan_term(value) for key, value in row.items()} for row in node.p.res]

    def run(index, solution):
        for row in rows:
            if all(solution.get(key, value) == value for key, value in row.items()):
                yield {**solution, **row}

    return run


def _project(node) -> Plan:
    inner, variables = _pattern(node.p), [str(v) for v in node.PV]

    def run(index, solution):
        for found in inner(index, solution):
            yield {v: found[v] for v in variables if v in found}

    return run


def _distinct(node) -> Plan:
    inner = _pattern(node.p)

    def run(index, solution):
        seen = set()
        for found in inner(index, solution):
            key = frozenset(found.items())
            if key not in seen:
                seen.add(key)
                yield found

    return run


def _order_by(node) -> Plan:
    """ORDER BY: unbound first, then blank nodes, IRIs and literals (SPARQL 1.1, 15.1), each in its own order."""
    inner = _pattern(node.p)
    conditions = [(_expression(c.expr), c.order == "DESC") for c in node.expr]

    def run(index, solution):
        found = list(inner(index, solution))
        for value, descending in reversed(conditions):  # a stable sort per key, the last key first
            found.sort(key=lambda row: _order_key(value, index, row), reverse=descending)
        return iter(found)

    return run


def _order_key(value: Expression, index: TripleIndex, row: Solution) -> tuple:
    try:
        term = value(index, row)
    except ExpressionError:
        return (0, "")
    if isinstance(term, Lit):
        number = _number(term)
        return (3, "", number) if number is not None else (3, term.value, 0)
    return (2, term, 0)


_PATTERNS = {"BGP": _bgp, "Join": _join_node, "LeftJoin": _left_join, "Filter": _filter, "Extend": _extend,
             "ToMultiSet": _values, "Project": _project, "Distinct": _distinct, "OrderBy": _order_by}


# ---------------------------------------------------------------- expressions

def _expression(node) -> Expression:
    """The function computing an expression's value (a plan term) for a solution; ExpressionError for an error."""
    if isinstance(node, Variable):
        node = str(node)

        def variable(index, solution):
            if node not in solution:
                raise ExpressionError(f"?{node} is unbound")
            return solution[node]
        return variable
    if isinstance(node, (URIRef, Literal)):
        constant = plan_term(node)
        return lambda index, solution: constant
    if not isinstance(node, CompValue) or node.name not in _EXPRESSIONS:
        raise ValueError(f"the query plans do not compile the expression {getattr(node, 'name', node)!r}")
    return _EXPRESSIONS[node.name](node)


def _holds(condition: Expression, index: TripleIndex, solution: Solution) -> bool:
    """A filter's test: the effective boolean value of ``condition``, an error counting as false."""
    try:
        return _truth(condition(index, solution))
    except ExpressionError:
        return False


def _truth(term) -> bool:
    """The effective boolean value of a term (SPARQL 1.1, 17.2.2); ExpressionError for an IRI."""
    if term is TRUE or term is FALSE:
        return term is TRUE
    if isinstance(term, Lit):
        if term.datatype == BOOLEAN:
            return term.value in ("true", "1")
        number = _number(term)
        if number is not None:
            return number != 0
        if term.datatype is None:
            return term.value != ""
    raise ExpressionError(f"no boolean value for {term!r}")


def _number(term: Lit) -> float | None:
    """The value of a numeric literal (xsd:integer, decimal, double, float and the integer types), else None."""
    if term.datatype is None or not term.datatype.startswith(XSD) or term.datatype[len(XSD):] in (
            "string", "boolean", "dateTime", "date", "time", "anyURI"):
        return None
    try:
        return float(term.value)
    except ValueError:
        return None


def _boolean(value: bool) -> Lit:
    return TRUE if value else FALSE


def _relational(node) -> Expression:
    """= and != as RDFterm-equal (SPARQL 1.1, 17.4.1.7): the same term, or numbers of one value; different IRIs or
    plain strings are unequal, other pairs of different terms an error."""
    if node.op not in ("=", "!="):
        raise ValueError(f"the query plans do not compile the operator {node.op}")
    left, right, wanted = _expression(node.expr), _expression(node.other), node.op == "="

    def compare(index, solution):
        a, b = left(index, solution), right(index, solution)
        if a == b:
            return _boolean(wanted)
        if isinstance(a, Lit) and isinstance(b, Lit):
            x, y = _number(a), _number(b)
            if x is not None and y is not None:
                return _boolean((x == y) == wanted)
            if a.datatype is not None or b.datatype is not None or a.language or b.language:
                raise ExpressionError(f"cannot compare {a!r} and {b!r}")
        return _boolean(not wanted)

    return compare


def _and(node) -> Expression:
    """&&: false if any operand is false, else an error if any is one, else true."""
    operands = [_expression(node.expr)] + [_expression(other) for other in node.other]
    return _logical(operands, stop=False)


def _or(node) -> Expression:
    """||: true if any operand is true, else an error if any is one, else false."""
    operands = [_expression(node.expr)] + [_expression(other) for other in node.other]
    return _logical(operands, stop=True)


def _logical(operands: list[Expression], stop: bool) -> Expression:
    def combine(index, solution):
        error = None
        for operand in operands:
            try:
                if _truth(operand(index, solution)) == stop:
                    return _boolean(stop)
            except ExpressionError as found:
                error = found
        if error is not None:
            raise error
        return _boolean(not stop)

    return combine


def _not(node) -> Expression:
    inner = _expression(node.expr)
    return lambda index, solution: _boolean(not _truth(inner(index, solution)))


def _bound(node) -> Expression:
    variable = str(node.arg)
    return lambda index, solution: _boolean(variable in solution)


def _if(node) -> Expression:
    test, then, otherwise = _expression(node.arg1), _expression(node.arg2), _expression(node.arg3)
    return lambda index, solution: (then if _truth(test(index, solution)) else otherwise)(index, solution)


def _exists(node) -> Expression:
    """EXISTS and NOT EXISTS: whether the pattern, the solution substituted, has a solution."""
    inner, wanted = _pattern(node.graph), node.name == "Builtin_EXISTS"
    return lambda index, solution: _boolean(next(inner(index, solution), None) is not None) if wanted else \
        _boolean(next(inner(index, solution), None) is None)


_EXPRESSIONS = {"RelationalExpression": _relational, "ConditionalAndExpression": _and,
                "ConditionalOrExpression": _or, "UnaryNot": _not, "Builtin_BOUND": _bound, "Builtin_IF": _if,
                "Builtin_EXISTS": _exists, "Builtin_NOTEXISTS": _exists}
