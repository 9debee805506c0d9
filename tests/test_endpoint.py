"""A store of scenes on a real triple store over HTTP (reasoner.endpoint, --endpoint): an Oxigraph server started on a
loopback port, scenes written by the Graph Store Protocol and queried back by the SPARQL Protocol; and servers that
refuse, do not answer, or answer garbage, each ending in one line."""

import http.server
import shutil
import socket
import subprocess
import sys
import threading
import time
from datetime import datetime, timezone
from pathlib import Path
from urllib.request import urlopen

import pytest

from conftest import ROOT, SCENES
from reasoner.endpoint import Endpoint
from reasoner.errors import QueryError, StoreError
from reasoner.scene import read_scene

GRASPED = (ROOT / "queries/examples/objects_that_afford_grasping.rq").read_text()
WHEN = datetime(2026, 5, 1, 12, 0, tzinfo=timezone.utc)


def free_port() -> int:
    with socket.socket() as probe:
        probe.bind(("127.0.0.1", 0))
        return probe.getsockname()[1]


def afford(*args):
    done = subprocess.run([sys.executable, "-m", "reasoner.cli", *map(str, args)], capture_output=True, text=True,
                          cwd=ROOT)
    return done.returncode, done.stdout, done.stderr


@pytest.fixture
def server(tmp_path):
    """An Oxigraph server (the oxigraph package's binary) on a free loopback port, its default graph the union of
    its graphs; its query URL."""
    binary = shutil.which("oxigraph", path=str(Path(sys.executable).parent)) or shutil.which("oxigraph")
    assert binary, "no oxigraph server binary: pip install oxigraph (the dev extra has it)"
    port = free_port()
    process = subprocess.Popen([binary, "serve", "--location", str(tmp_path / "server"), "--bind",
                                f"127.0.0.1:{port}", "--union-default-graph"], stdout=subprocess.DEVNULL,
                               stderr=subprocess.PIPE)
    url = f"http://127.0.0.1:{port}"
    for _ in range(100):
        try:
            urlopen(url + "/", timeout=1).close()
            break
        except OSError:
            time.sleep(0.1)
    try:
        yield url + "/query"
    finally:
        process.terminate()
        process.wait(timeout=10)


def test_scenes_written_to_a_server_are_queried_back(server, kb):
    endpoint = Endpoint(server)
    first = endpoint.add(kb, read_scene(SCENES / "scene1.json"), WHEN)
    endpoint.add(kb, read_scene(SCENES / "scene2.json"), WHEN.replace(hour=13))
    assert first.graph == "urn:affordances:scene:scene%201/observed/2026-05-01T12:00:00Z"
    seen = endpoint.observations()
    assert [(o.scene, o.observed, o.triples) for o in seen] == [("scene 1", "2026-05-01T12:00:00Z", first.triples),
                                                                ("scene 2", "2026-05-01T13:00:00Z", seen[1].triples)]
    assert endpoint.query(GRASPED, "q", "csv").split() == ["object", "apple", "blue_plate", "box", "cup", "jar"]
    ask = "ASK { GRAPH <https://w3id.org/manipulation-affordances/ontology> { ?s ?p ?o } }"
    assert endpoint.query(ask, "q", "tsv") == "true\n"  # the ontology in a graph of its own
    assert endpoint.remove(first.graph) == seen[0]
    assert [o.scene for o in endpoint.observations()] == ["scene 2"]


def test_the_command_line_speaks_to_a_server(server):
    code, out, err = afford("store", "add", SCENES / "scene3.json", "--endpoint", server, "--observed",
                            "2026-05-01T12:00:00Z")
    assert code == 0 and err == "" and out.startswith("added scene 'scene 3' observed at 2026-05-01T12:00:00Z")
    code, out, err = afford("store", "list", "--endpoint", server)
    assert code == 0 and "<urn:affordances:scene:scene%203/observed/2026-05-01T12:00:00Z>" in out
    code, out, err = afford("sparql", ROOT / "queries/examples/objects_that_afford_grasping.rq", "--endpoint", server,
                            "--format", "tsv")
    assert code == 0 and out.split("\n")[0] == "?object" and '"orange"' in out


def test_a_scene_added_twice_an_absent_graph_and_an_update_are_refused(server, kb):
    endpoint = Endpoint(server)
    endpoint.add(kb, read_scene(SCENES / "scene1.json"), WHEN)
    before = endpoint.observations()
    with pytest.raises(StoreError, match="observed at 2026-05-01T12:00:00Z is in the store already"):
        endpoint.add(kb, read_scene(SCENES / "scene1.json"), WHEN)
    with pytest.raises(StoreError, match="holds no scene in a graph <urn:x>"):
        endpoint.remove("urn:x")
    with pytest.raises(StoreError, match="is not an IRI"):
        endpoint.remove("not an iri")
    with pytest.raises(QueryError, match="a SPARQL update"):
        endpoint.query("DROP ALL", "u.rq")
    assert endpoint.observations() == before


def test_an_endpoint_that_refuses_connections():
    with pytest.raises(StoreError, match=r"^http://127.0.0.1:\d+/query: refuses connections"):
        Endpoint(f"http://127.0.0.1:{free_port()}/query").observations()
    code, out, err = afford("store", "list", "--endpoint", f"http://127.0.0.1:{free_port()}/query")
    assert code == 2 and out == "" and err.count("\n") == 1 and "refuses connections" in err


def test_an_endpoint_that_does_not_answer_in_time():
    listener = socket.socket()
    listener.bind(("127.0.0.1", 0))
    listener.listen()
    try:  # it accepts the connection and says nothing
        endpoint = Endpoint(f"http://127.0.0.1:{listener.getsockname()[1]}/query", timeout=0.5)
        started = time.perf_counter()
        with pytest.raises(StoreError, match="no answer within 0.5 s"):
            endpoint.query(GRASPED)
        assert time.perf_counter() - started < 10
    finally:
        listener.close()


class Garbage(http.server.BaseHTTPRequestHandler):
    """Answers every request with 200 and text that is no SPARQL, or with 500 for /broken."""

    def _answer(self) -> None:
        self.rfile.read(int(self.headers.get("Content-Length") or 0))
        self.send_response(500 if self.path.startswith("/broken") else 200)
        self.send_header("Content-Type", "text/html")
        self.end_headers()
        if self.command != "HEAD":
            self.wfile.write(b"<html>hello\nthere</html>")

    do_GET = do_POST = do_PUT = do_HEAD = do_DELETE = _answer

    def log_message(self, *_):
        pass


@pytest.fixture
def garbage():
    server = http.server.ThreadingHTTPServer(("127.0.0.1", 0), Garbage)
    thread = threading.Thread(target=server.serve_forever, daemon=True)
    thread.start()
    try:
        yield f"http://127.0.0.1:{server.server_address[1]}"
    finally:
        server.shutdown()
        server.server_close()


def test_an_endpoint_that_answers_garbage_or_an_error(garbage, kb):
    with pytest.raises(StoreError, match="answered what is no SPARQL result"):
        Endpoint(garbage + "/query").query(GRASPED)
    with pytest.raises(StoreError, match="answered what is no SPARQL result"):
        Endpoint(garbage + "/query").observations()
    with pytest.raises(StoreError, match=r"answered HTTP 500 to POST \(<html>hello\)"):
        Endpoint(garbage + "/broken/query").query(GRASPED)
    code, out, err = afford("sparql", ROOT / "queries/examples/why_denied.rq", "--endpoint", garbage + "/query")
    assert code == 2 and out == "" and err.count("\n") == 1 and "answered what is no SPARQL result" in err


@pytest.mark.parametrize("url", ["ftp://host/query", "not a url", "http:///query", "http://host/q uery"])
def test_an_endpoint_url_that_is_no_http_url(url):
    with pytest.raises(StoreError, match="--endpoint: not an http"):
        Endpoint(url)
