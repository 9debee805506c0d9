"""The ``afford`` command line: analyze, sparql, export, table2 and check, plus the subcommands other packages
register under the entry-point group ``afford.commands`` (each a function ``register(subparsers)``)."""

from __future__ import annotations

import argparse
import json
import os
import sys
from importlib.metadata import entry_points

from .errors import AffordanceError, OutputError, QueryError, StoreError, one_line
from .inputs import input_file, output_file, shown
from .format_names import FORMATS
from .text_table import format_table

EXIT_BAD_INPUT = 2
#: The exit code after Ctrl-C (128 + SIGINT, as a shell gives a command that a signal interrupted).
EXIT_INTERRUPTED = 130
#: The options that send a command's results to a file instead of standard output (export's -o, perceive's --out).
RESULT_FILES = ("output", "out")


def main(argv: list[str] | None = None) -> int:
    """Run the command line; return the exit code (2 for bad input, with a one-line message on stderr; 130 after
    Ctrl-C, with one line too, wherever it comes: loading the plug-ins, reading, computing or writing)."""
    try:
        argv = sys.argv[1:] if argv is None else argv
        parser, sub = _built_in_parser()
        # A built-in command needs no plug-in: not loading them keeps numpy, scipy and open3d off the analysis path.
        if not (argv and argv[0] in sub.choices):
            _add_plugin_commands(sub)
        args = parser.parse_args(argv)
        return run_guarded(lambda: args.run(args),
                           needs_output=not any(getattr(args, option, None) for option in RESULT_FILES))
    except KeyboardInterrupt:
        return _interrupted()


def run_guarded(work, needs_output: bool = True) -> int:
    """Run ``work()`` (a command, returning its exit code) as the command line does: bad input (an
    AffordanceError), output that cannot be written and Ctrl-C end in one line on stderr and exit codes 2 or 130,
    never a traceback. ``needs_output``: the results go to standard output (not to a file)."""
    try:
        if sys.stdout is None and needs_output:  # run with >&-
            raise OutputError("standard output is closed, and the results are printed there")
        code = work()
        if sys.stdout is not None:
            sys.stdout.flush()  # so that a full disk shows here, not when Python exits
        return code
    except AffordanceError as error:
        print(f"afford: error: {error}", file=sys.stderr)
        return EXIT_BAD_INPUT
    except KeyboardInterrupt:
        return _interrupted()
    except BrokenPipeError:  # the reader stopped reading (afford ... | head): not an error
        _discard_output()
        return 0
    except OSError as error:
        if error.filename is not None:  # a file a plug-in command could not read or write
            print(f"afford: error: {shown(error.filename)}: {one_line(error.strerror or error)}", file=sys.stderr)
            return EXIT_BAD_INPUT
        _discard_output()  # what was printed cannot be written: a full disk, an I/O error
        print(f"afford: error: cannot write to standard output ({one_line(error.strerror or error)})",
              file=sys.stderr)
        return EXIT_BAD_INPUT


def _interrupted() -> int:
    """Say in one line that the user interrupted the command (Ctrl-C), and give its exit code."""
    _discard_output()  # half-written results are not flushed at exit
    try:
        print("afford: interrupted", file=sys.stderr)
    except (OSError, ValueError, AttributeError):
        pass
    return EXIT_INTERRUPTED


def _discard_output() -> None:
    """Point standard output at /dev/null, so that Python's last flush of what could not be written fails no more."""
    try:
        os.dup2(os.open(os.devnull, os.O_WRONLY), sys.stdout.fileno())
    except (AttributeError, OSError, ValueError):  # no standard output, or one without a file descriptor
        pass


def _add_plugin_commands(sub) -> None:
    """Add the subcommands registered under ``afford.commands`` to ``sub`` (an argparse sub-parsers action)."""
    for entry_point in sorted(entry_points(group="afford.commands"), key=lambda e: e.name):
        entry_point.load()(sub)


def _built_in_parser():
    """The argument parser with the built-in subcommands, and its sub-parsers action."""
    parser = argparse.ArgumentParser(prog="afford", description="Context-dependent action affordances of a "
                                     "tabletop scene from an ontology of manipulation actions.")
    sub = parser.add_subparsers(dest="command", required=True, metavar="COMMAND")

    analyze = sub.add_parser("analyze", help="verdicts of every action for a main object of a scene")
    analyze.add_argument("scene", help="scene file (.json or .ttl)")
    analyze.add_argument("--main", required=True, help="id of the main object")
    analyze.add_argument("--primary", help="id of the primary object (for actions that take it from the selection)")
    analyze.add_argument("--secondary", help="id of the secondary object (likewise)")
    _ontology_option(analyze)
    _knowledge_option(analyze)
    analyze.add_argument("--json", action="store_true", help="print the result as JSON")
    analyze.add_argument("--categories-from-labels", action="store_true",
                         help="take an object's label as its category where it is a category's label (said in the "
                              "output; off by default: a label is a name, not knowledge)")
    analyze.set_defaults(run=run_analyze)

    sparql = sub.add_parser("sparql", help="run a SPARQL query over ontology, scene and inferred affordances, or over "
                                           "a store of scenes")
    sparql.add_argument("files", nargs="+", metavar="[SCENE] QUERY.rq",
                        help="scene file (.json or .ttl) and SPARQL 1.1 query file (.rq); only the query with --store")
    _store_options(sparql, "query the scenes of this store (afford store) instead of a scene")
    _ontology_option(sparql)
    _knowledge_option(sparql)
    sparql.add_argument("--format", choices=FORMATS, default=None,
                        help="rows and yes-no answers: table (default), json, xml, csv or tsv (the W3C SPARQL 1.1 "
                             "results formats); graphs (construct, describe): turtle (default) or ntriples")
    sparql.add_argument("--timeout", default=None, metavar="SECONDS",
                        help="end the query after this many seconds (default 60; 0: no limit)")
    _graph_options(sparql)
    sparql.set_defaults(run=run_sparql)

    export = sub.add_parser("export", help="write ontology, scene and inferred affordances as one RDF document")
    export.add_argument("scene", help="scene file (.json or .ttl)")
    _ontology_option(export)
    _knowledge_option(export)
    export.add_argument("--format", choices=("turtle", "xml"), required=True, help="RDF serialisation")
    export.add_argument("--output", "-o", help="file to write (default: standard output)")
    _graph_options(export)
    export.set_defaults(run=run_export)

    store = sub.add_parser("store", help="a persistent store of scenes and their affordances (Oxigraph, on disk)")
    actions = store.add_subparsers(dest="store_command", required=True, metavar="ACTION")
    add = actions.add_parser("add", help="record a scene with its affordances as one named graph")
    add.add_argument("scene", help="scene file (.json or .ttl)")
    add.add_argument("--observed", metavar="TIME", help="when it was observed, ISO 8601 (default: now; UTC if no zone)")
    add.add_argument("--all-bindings", action="store_true", help="every binding of every action's roles (see sparql)")
    _ontology_option(add)
    _knowledge_option(add)
    listing = actions.add_parser("list", help="the scenes of the store, oldest first")
    remove = actions.add_parser("remove", help="remove a scene (its named graph) from the store")
    remove.add_argument("graph", help="the IRI of its named graph, as afford store list shows it")
    for action in (add, listing, remove):
        _store_options(action, "the store's folder (default: $XDG_DATA_HOME/affordances/store)")
    store.set_defaults(run=run_store)

    table2 = sub.add_parser("table2", help="the paper's Table 2 reproduced from the shipped scenes")
    _ontology_option(table2)
    table2.set_defaults(run=run_table2)

    check = sub.add_parser("check", help="check the ontology's consistency with HermiT (needs Java)")
    _ontology_option(check)
    check.add_argument("--allow-network", action="store_true",
                       help="fetch owl:imports given as http(s) IRIs (by default only local files are imported)")
    check.set_defaults(run=run_check)

    return parser, sub


def _ontology_option(parser: argparse.ArgumentParser) -> None:
    parser.add_argument("--ontology", help="ontology file in RDF/XML (default: the shipped ontology)")


def _knowledge_option(parser: argparse.ArgumentParser) -> None:
    parser.add_argument("--knowledge", metavar="FILE", help="object knowledge about the scene's objects in RDF (.ttl, "
                        ".nt, .owl or .rdf), added to what the scene states (docs/knowledge.md)")


def _read_scene(path: str, knowledge: str | None):
    """The scene file at ``path``, with the knowledge file ``knowledge`` (if given) added."""
    from .scene import read_scene

    scene = read_scene(path)
    if knowledge is None:
        return scene
    from .knowledge_file import read_knowledge

    return read_knowledge(knowledge, scene)


def _store_options(parser: argparse.ArgumentParser, store_help: str) -> None:
    """--store DIR, or --endpoint URL [--graph-store URL]: where the scenes of afford store are kept."""
    parser.add_argument("--store", metavar="DIR", help=store_help)
    parser.add_argument("--endpoint", metavar="URL", help="a SPARQL 1.1 endpoint (query URL) holding the scenes instead")
    parser.add_argument("--graph-store", metavar="URL",
                        help="the endpoint's Graph Store Protocol URL (default: 'store' beside the query URL, as "
                             "Oxigraph server has it)")


def _scenes(args):
    """The store the arguments name, opened: an Endpoint (--endpoint), or the on-disk store (--store, or the
    default folder); a context manager."""
    from contextlib import nullcontext

    if args.endpoint is not None:
        from .endpoint import DEFAULT_TIMEOUT, Endpoint

        if args.store is not None:
            raise StoreError("give --store or --endpoint, not both")
        seconds = getattr(args, "seconds", None) or DEFAULT_TIMEOUT
        return nullcontext(Endpoint(args.endpoint, args.graph_store, seconds))
    from .store import open_store

    return open_store(args.store)


def _graph_options(parser: argparse.ArgumentParser) -> None:
    """The options that choose what the full graph holds (reasoner.affordance_graph.full_graph)."""
    parser.add_argument("--main", help="the affordances of this object only (default: of every object)")
    parser.add_argument("--all-bindings", action="store_true",
                        help="every binding of every action's roles with its own verdict, reasons and bound steps "
                             "(default: the permitted bindings, and the others' reasons grouped)")


def run_analyze(args) -> int:
    """afford analyze: the verdicts as a table, or as JSON with --json; grounded primitives for a scene with clouds."""
    from .analysis import analyse
    from .grounding import ground_analysis
    from .knowledge import load_knowledge_base

    scene = _read_scene(args.scene, args.knowledge)
    kb = load_knowledge_base(args.ontology)
    result = analyse(kb, scene, args.main, args.primary, args.secondary,
                     categories_from_labels=args.categories_from_labels)
    grounded, note = ground_analysis(kb, scene, result)
    if args.json:
        print(json.dumps(result.to_dict(grounded), indent=2, allow_nan=False))
        if note:
            print(note, file=sys.stderr)
        return 0
    from .topology import describe_subgraph

    print(f"scene: {result.scene}    main: {result.main}    support: {result.support or '(none)'}")
    print(f"topology: {list(result.topology)}")
    for subgraph in result.subgraphs:
        print(f"  {describe_subgraph(result.main, result.support, subgraph)}")
    for text in result.notes:
        print(f"note: {text}")
    rows = []
    for entry in result.actions:
        bindings = _other_bindings(entry)
        detail = "; ".join(entry.reasons) if entry.reasons else " -> ".join(p.text for p in entry.primitives)
        if entry.knowledge and not entry.reasons:  # a permitted action that knowledge decided: what held, first
            detail = "; ".join(entry.knowledge) + ": " + detail
        rows.append((entry.action, entry.verdict, bindings, detail))
    print()
    print(format_table(("action", "verdict", "bindings", "reason / primitives"), rows))
    if note:
        print(f"\n{note}")
    if any(grounding is not None for grounding in grounded):
        print(f"\ngrounded primitives (clouds {scene.clouds}; metres, cloud frame; R's columns are the tool axes, "
              "z into the object):")
        for entry, grounding in zip(result.actions, grounded):
            if grounding is not None:
                _print_grounding(entry, grounding)
    return 0


def _other_bindings(entry) -> str:
    """The bindings of an entry other than the hand and the main, as 'role=object, ...'."""
    return ", ".join(f"{role}={obj}" for role, obj in entry.bindings.items() if role not in ("hand", "main"))


def _print_grounding(entry, grounding) -> None:
    bindings = _other_bindings(entry)
    print(f"  {entry.action}" + (f" ({bindings})" if bindings else "") + ":")
    if grounding.error:
        print(f"    cannot be grounded: {grounding.error}")
    for step in grounding.steps:
        if step.rotation is None:
            print(f"    {step.index}. {step.text}")
            continue
        rotation = "[" + ", ".join("[" + ", ".join(f"{v:.2f}" for v in row) + "]" for row in step.rotation) + "]"
        translation = ", ".join(f"{v:.3f}" for v in step.translation)
        print(f"    {step.index}. {step.text}: p = [{translation}], R = {rotation}")


def run_sparql(args) -> int:
    """afford sparql: the answer of a query over ontology, scene and affordances, in --format; the query ends
    after --timeout seconds (60 by default)."""
    from .affordance_graph import full_graph
    from .knowledge import load_knowledge_base
    from .queries import DEFAULT_TIME_LIMIT, with_time_limit
    from .result_formats import sparql_text

    seconds = _seconds(args.timeout, DEFAULT_TIME_LIMIT)
    stored = args.store is not None or args.endpoint is not None
    wanted = 1 if stored else 2
    if len(args.files) != wanted:
        raise QueryError("afford sparql takes a scene file and a query file, or a query file alone with --store or "
                         f"--endpoint (got {len(args.files)} files)")
    path = input_file(args.files[-1], "query file", QueryError)
    try:
        text = path.read_text(encoding="utf-8")
    except (OSError, UnicodeDecodeError) as error:
        raise QueryError(f"{path}: cannot be read as a text file ({error})") from None
    if stored:
        args.seconds = seconds

        def answer() -> str:  # the store is opened in the limited process: a fork takes no RocksDB threads along
            with _scenes(args) as scenes:
                return scenes.query(text, str(path), args.format)

        sys.stdout.write(with_time_limit(answer, seconds, str(path)))
        return 0
    scene = _read_scene(args.files[0], args.knowledge)
    graph = full_graph(load_knowledge_base(args.ontology), scene, main=args.main, all_bindings=args.all_bindings)
    sys.stdout.write(with_time_limit(lambda: sparql_text(text, graph, str(path), args.format), seconds, str(path)))
    return 0


def run_store(args) -> int:
    """afford store add | list | remove: record scenes in a store, list them, remove one."""
    if args.store_command == "add":
        from .knowledge import load_knowledge_base
        from .store import observed_time

        scene = _read_scene(args.scene, args.knowledge)
        kb = load_knowledge_base(args.ontology)
        observed = observed_time(args.observed)
        with _scenes(args) as store:
            seen = store.add(kb, scene, observed, all_bindings=args.all_bindings)
        print(f"added scene {seen.scene!r} observed at {seen.observed} as <{seen.graph}> ({seen.triples:,} triples)")
    elif args.store_command == "list":
        with _scenes(args) as store:
            rows = [(f"<{o.graph}>", o.scene, o.observed, f"{o.triples:,}") for o in store.observations()]
        print(format_table(("graph", "scene", "observed", "triples"), rows))
    else:
        with _scenes(args) as store:
            gone = store.remove(args.graph)
        print(f"removed scene {gone.scene!r} observed at {gone.observed} (<{gone.graph}>)")
    return 0


def _seconds(given: str | None, default: float) -> float:
    """--timeout's value as a number of seconds (0: no limit), or QueryError saying it is none."""
    if given is None:
        return default
    try:
        seconds = float(given)
    except ValueError:
        seconds = -1.0
    if not (0 <= seconds < float("inf")):
        raise QueryError(f"--timeout: expected a number of seconds, 0 or more (0: no limit), got {shown(given)!r}")
    return seconds


def run_export(args) -> int:
    """afford export: ontology, scene and affordances as one Turtle or RDF/XML document (Oxigraph's serializers)."""
    from .affordance_graph import full_triples, graph_namespaces
    from .engine import serialize
    from .knowledge import load_knowledge_base

    output = None if args.output is None else output_file(args.output, "--output")  # checked before any work
    scene = _read_scene(args.scene, args.knowledge)
    kb = load_knowledge_base(args.ontology)
    triples = full_triples(kb, scene, args.main, args.all_bindings)
    text = serialize(triples, args.format, (*kb.graph.namespaces(), *graph_namespaces(scene)))
    if output is not None:
        try:
            output.write_text(text, encoding="utf-8")
        except OSError as error:
            raise OutputError(f"{shown(output)}: cannot be written ({error.strerror})") from None
    else:
        sys.stdout.write(text)
    return 0


def run_table2(args) -> int:
    """afford table2: the reproduced Table 2 beside the paper's, and the number of agreeing cells."""
    from .knowledge import load_knowledge_base
    from .table2 import reproduce_table2, table2_text

    cells = reproduce_table2(load_knowledge_base(args.ontology))
    print(table2_text(cells))
    return 0 if all(cell.agrees for cell in cells) else 1


def run_check(args) -> int:
    """afford check: load the ontology with owlready2 and let HermiT (Java) check its consistency."""
    from .consistency import check_consistency

    report = check_consistency(args.ontology, allow_network=args.allow_network)
    print(report)
    return 0 if report.sound else 1


if __name__ == "__main__":
    sys.exit(main())
