"""Speed of a store of scenes (issue 11): adding a scene of the paper's size, and a query across all of them, on the
on-disk Oxigraph store and through a local Oxigraph server, beside rdflib's in-memory Dataset with the same quads.

    python benchmarks/bench_store.py [--scenes 1000]

The scenes are the paper's three, observed one second apart in turn. Targets: adding one under 50 ms, the query
("every scene in which some object affords push apart") under 200 ms.
"""

from __future__ import annotations

import argparse
import shutil
import socket
import statistics
import subprocess
import sys
import tempfile
import time
from datetime import datetime, timedelta, timezone
from pathlib import Path
from urllib.request import urlopen

ROOT = Path(__file__).resolve().parent.parent
sys.path.insert(0, str(ROOT))

import pyoxigraph  # noqa: E402
from rdflib import Dataset  # noqa: E402

from reasoner.endpoint import Endpoint  # noqa: E402
from reasoner.knowledge import load_knowledge_base  # noqa: E402
from reasoner.scene import read_scene  # noqa: E402
from reasoner.store import open_store  # noqa: E402

QUERY = """PREFIX aff: <https://w3id.org/manipulation-affordances/ontology#>
SELECT DISTINCT ?g WHERE { GRAPH ?g { ?a aff:actionId "push_apart" ; aff:hasVerdict aff:permitted } } ORDER BY ?g"""
START = datetime(2026, 5, 1, tzinfo=timezone.utc)


def fill(store, kb, scenes, count: int, first: int = 0) -> list[float]:
    """Add the scenes ``first`` to ``first + count`` (one second apart); the time of each add, in seconds."""
    times = []
    for index in range(first, first + count):
        started = time.perf_counter()
        store.add(kb, scenes[index % len(scenes)], START + timedelta(seconds=index))
        times.append(time.perf_counter() - started)
    return times


def timed_query(work, runs: int = 5) -> tuple[float, str]:
    answer = work()
    started = time.perf_counter()
    for _ in range(runs):
        work()
    return (time.perf_counter() - started) / runs, answer


def server(folder: Path):
    binary = shutil.which("oxigraph", path=str(Path(sys.executable).parent)) or shutil.which("oxigraph")
    with socket.socket() as probe:
        probe.bind(("127.0.0.1", 0))
        port = probe.getsockname()[1]
    process = subprocess.Popen([binary, "serve", "--location", str(folder), "--bind", f"127.0.0.1:{port}"],
                               stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL)
    for _ in range(100):
        try:
            urlopen(f"http://127.0.0.1:{port}/", timeout=1).close()
            break
        except OSError:
            time.sleep(0.1)
    return process, f"http://127.0.0.1:{port}/query"


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--scenes", type=int, default=1000, help="scenes in the store (default 1000)")
    parser.add_argument("--baseline-scenes", type=int, default=100,
                        help="scenes in rdflib's Dataset (default 100: it holds some 3,600 quads in 12 MB a scene)")
    args = parser.parse_args()
    count, base_count = args.scenes, min(args.scenes, args.baseline_scenes)
    kb = load_knowledge_base()
    scenes = [read_scene(ROOT / f"scenes/scene{n}.json") for n in (1, 2, 3)]
    folder = Path(tempfile.mkdtemp(prefix="afford-bench-store-"))
    print(f"a store of {count:,} scenes (the paper's three in turn); ms")
    with open_store(folder / "store") as store:
        adds = fill(store, kb, scenes, base_count)
        quads = store._store.dump(format=pyoxigraph.RdfFormat.N_QUADS)  # the baseline's
        base_answer = store.query(QUERY, "q", "csv")
        adds += fill(store, kb, scenes, count - base_count, base_count)
        seconds, answer = timed_query(lambda: store.query(QUERY, "q", "csv"))
    rows = answer.count("\n") - 1
    print(f"on-disk Oxigraph store: add median {statistics.median(adds) * 1000:.1f}, last 100 "
          f"{statistics.mean(adds[-100:]) * 1000:.1f} (target 50); query {seconds * 1000:.1f} (target 200), "
          f"{rows} scenes")
    process, url = server(folder / "server")
    try:
        endpoint = Endpoint(url)
        adds = fill(endpoint, kb, scenes, count)
        seconds_server, answer_server = timed_query(lambda: endpoint.query(QUERY, "q", "csv"))
    finally:
        process.terminate()
        process.wait()
    print(f"Oxigraph server (HTTP): add median {statistics.median(adds) * 1000:.1f}; query "
          f"{seconds_server * 1000:.1f}, {answer_server.count(chr(10)) - 1} scenes")
    dataset = Dataset()
    started = time.perf_counter()
    dataset.parse(data=quads, format="nquads")
    loaded = time.perf_counter() - started
    base, _ = timed_query(lambda: list(dataset.query(QUERY)), runs=1)
    print(f"baseline, rdflib's Dataset with the first {base_count} scenes ({len(quads.splitlines()):,} quads): loaded "
          f"in {loaded:.1f} s; query {base * 1000:.0f} ms, {base_answer.count(chr(10)) - 1} scenes (ratio to the "
          f"store's query over all {count}: {base / seconds:.1f})")


if __name__ == "__main__":
    main()
