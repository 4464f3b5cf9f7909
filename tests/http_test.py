#!/usr/bin/python3
"""The HTTP/JSON face of starref-server (starref-server --http-listen), through Python's standard
http.client and curl against the real server on 127.0.0.1: a whole flight over HTTP only, server-
sent events, attitude errors as NDJSON and CSV, bad requests answered precisely, security as on
gRPC, and /metrics read by Debian's prometheus_client parser.

  http_test.py BUILD_DIR SOURCE_DIR SCRATCH_DIR
"""
import http.client
import json
import os
import re
import socket
import ssl
import subprocess
import threading
import time
import unittest

from google.protobuf import json_format
from prometheus_client.parser import text_string_to_metric_families

import harness
from harness import (EOP, SCRATCH, SOURCE, STARREF, Postgres, Server, cli, flight, pb, read_batches, tokens_file,
                     without_ids)
import grpc  # noqa: E402

AXES = ("roll", "pitch", "yaw")
# A client that drips its request is closed after this long (--http-request-timeout-s).
SLOW_CLIENT_TIMEOUT_S = 2
# The summary through HTTP is the offline one: the same numbers, printed the same way; 1e-9 deg
# allows only for JSON's round trip of doubles (exact in practice).
SUMMARY_TOLERANCE_DEG = 1e-9


def batch_json(batch):
    return json_format.MessageToDict(batch, preserving_proto_field_name=True)


class Http:
    """Requests to one server's HTTP port; each answer as (status, headers, parsed JSON or text)."""

    def __init__(self, port, token=None):
        self.port, self.token = port, token

    def request(self, method, path, body=None, headers=None, raw=None):
        conn = http.client.HTTPConnection("127.0.0.1", self.port, timeout=60)
        h = dict(headers or {})
        if self.token:
            h.setdefault("Authorization", "Bearer " + self.token)
        data = raw if raw is not None else (json.dumps(body) if body is not None else None)
        if data is not None:
            h.setdefault("Content-Type", "application/json")
        conn.request(method, path, body=data, headers=h)
        r = conn.getresponse()
        text = r.read().decode("utf-8", errors="replace")
        conn.close()
        ctype = r.getheader("Content-Type", "")
        return r.status, dict(r.getheaders()), json.loads(text) if ctype.startswith("application/json") else text


def start_server(*extra):
    return Server("--http-listen", "127.0.0.1:0", *extra)


class AFlightOverHttp(unittest.TestCase):
    @classmethod
    def setUpClass(cls):
        cls.server = start_server()
        cls.http = Http(cls.server.http_port)
        cls.ihdst, cls.ins = flight("figure8")
        cls.offline = json.loads(cli("estimate", "--ihdst", cls.ihdst, "--ins", cls.ins, "--eop", EOP).stdout)
        cls.batches = read_batches(cls.ihdst, cls.ins)

    @classmethod
    def tearDownClass(cls):
        cls.server.stop()

    def create(self, flight_id, **config):
        status, _, body = self.http.request("POST", "/v1/sessions", {"config": {"flight_id": flight_id, **config}})
        self.assertEqual(status, 200, body)
        return body["session"]["session_id"]

    def assertSummaryIsOffline(self, summary):
        for key in ("installation_error_deg", "misalignment_error_deg"):
            for a in AXES:
                self.assertAlmostEqual(summary[key][a], self.offline[key][a], delta=SUMMARY_TOLERANCE_DEG)
        self.assertEqual(summary["epochs"], self.offline["epochs"])
        self.assertEqual(summary["verdict"], self.offline["verdict"])

    def test_a_whole_flight_gives_the_offline_summary_and_a_repeated_batch_is_a_no_op(self):
        sid = self.create("http-flight")
        watcher = subprocess.Popen(["curl", "-sN", f"http://127.0.0.1:{self.server.http_port}/v1/sessions/{sid}/watch"],
                                   stdout=subprocess.PIPE, text=True)
        time.sleep(0.5)
        for b in self.batches:
            status, _, body = self.http.request("POST", f"/v1/sessions/{sid}/batches", {"batch": batch_json(b)})
            self.assertEqual(status, 200, body)
            self.assertEqual(int(body["ack"]["highest_sequence"]), b.sequence)
        # The same batch again: acknowledged with the current ack, not applied twice.
        status, _, body = self.http.request("POST", f"/v1/sessions/{sid}/batches", {"batch": batch_json(self.batches[2])})
        self.assertEqual(status, 200, body)
        self.assertEqual(int(body["ack"]["highest_sequence"]), len(self.batches))
        self.assertNotIn("estimate", body)  # nothing applied, no estimate due
        # A gap is refused naming the sequence expected.
        gap = pb.SampleBatch(sequence=len(self.batches) + 5)
        status, _, body = self.http.request("POST", f"/v1/sessions/{sid}/batches", {"batch": batch_json(gap)})
        self.assertEqual(status, 400, body)
        self.assertEqual(body["status"], "FAILED_PRECONDITION")
        self.assertIn(str(len(self.batches) + 1), body["message"])

        status, _, body = self.http.request("POST", f"/v1/sessions/{sid}:finalize")
        self.assertEqual(status, 200, body)
        summary = body["summary"]
        self.assertSummaryIsOffline(summary)
        status, _, again = self.http.request("GET", f"/v1/sessions/{sid}/summary")
        self.assertEqual((status, again["summary"]), (200, summary))

        # The SSE watcher saw running estimates during the flight and ends with the final one.
        out, _ = watcher.communicate(timeout=30)
        events = [json.loads(line[len("data: "):]) for line in out.splitlines() if line.startswith("data: ")]
        ids = [int(line[len("id: "):]) for line in out.splitlines() if line.startswith("id: ")]
        self.assertGreater(len(events), 3)
        self.assertEqual(ids, sorted(ids))
        self.assertTrue(events[-1]["final"])
        self.assertEqual(events[-1]["installation_error_deg"], summary["installation_error_deg"])
        self.assertNotIn("p95_abs", events[0]["ame_after_deg"]["yaw"])

        # Attitude errors: NDJSON pages and CSV, equal to what `starref errors` writes.
        expected = cli("errors", "--server", self.server.address, "--session", sid).stdout
        status, headers, csv = self.http.request("GET", f"/v1/sessions/{sid}/attitude-errors",
                                                 headers={"Accept": "text/csv"})
        self.assertEqual(status, 200)
        self.assertEqual(headers.get("Transfer-Encoding"), "chunked")  # streamed, not one body
        self.assertEqual(csv, expected)
        status, _, ndjson = self.http.request("GET", f"/v1/sessions/{sid}/attitude-errors?page_size=1000")
        pages = [json.loads(line) for line in ndjson.splitlines()]
        self.assertEqual(len(pages), 8)  # 7475 epochs, 1000 a page
        times = [t for p in pages for t in p["errors"]["time_ns"]]
        self.assertEqual(len(times), self.offline["epochs"]["paired"])
        after_yaw = [v for p in pages for v in p["errors"]["after_yaw_deg"]]
        csv_after_yaw = [float(r.split(",")[6]) for r in expected.splitlines()[3:]]  # two comments, a header
        for a, b in zip(after_yaw, csv_after_yaw):
            self.assertAlmostEqual(a, b, delta=1e-9)  # the CSV prints 9 decimals

    def test_append_batch_over_grpc_gives_the_same_summary(self):
        sid = self.create("grpc-append")
        for b in self.batches:
            r = self.server.stub.AppendBatch(pb.AppendBatchRequest(session_id=sid, batch=b), timeout=60)
            self.assertEqual(r.ack.highest_sequence, b.sequence)
        again = self.server.stub.AppendBatch(pb.AppendBatchRequest(session_id=sid, batch=self.batches[0]), timeout=60)
        self.assertEqual(again.ack.highest_sequence, len(self.batches))
        summary = self.server.stub.FinalizeSession(pb.FinalizeSessionRequest(session_id=sid), timeout=60).summary
        as_json = json_format.MessageToDict(summary, preserving_proto_field_name=True,
                                            including_default_value_fields=True)
        self.assertSummaryIsOffline(as_json)

    def test_a_python_sse_client_reads_events_with_increasing_ids(self):
        sid = self.create("python-sse")
        conn = http.client.HTTPConnection("127.0.0.1", self.server.http_port, timeout=30)
        conn.request("GET", f"/v1/sessions/{sid}/watch")
        r = conn.getresponse()
        self.assertEqual(r.status, 200)
        self.assertTrue(r.getheader("Content-Type").startswith("text/event-stream"))
        events = []

        def read():
            for raw in r:
                line = raw.decode().rstrip("\n")
                if line.startswith("data: "):
                    events.append(json.loads(line[6:]))
                    if events[-1].get("final"):
                        return
        reader = threading.Thread(target=read, daemon=True)
        reader.start()
        for b in self.batches:
            self.http.request("POST", f"/v1/sessions/{sid}/batches", {"batch": batch_json(b)})
        self.http.request("POST", f"/v1/sessions/{sid}:finalize")
        reader.join(timeout=30)
        conn.close()
        self.assertTrue(events and events[-1]["final"], events[-1:] if events else "no events")
        paired = [e["epochs"]["paired"] for e in events]
        self.assertEqual(paired, sorted(paired))


class Heartbeat(unittest.TestCase):
    def test_an_idle_watch_sends_a_comment_every_heartbeat(self):
        server = start_server("--http-heartbeat-s", "1")
        try:
            api = Http(server.http_port)
            sid = api.request("POST", "/v1/sessions", {"config": {"flight_id": "idle"}})[2]["session"]["session_id"]
            conn = http.client.HTTPConnection("127.0.0.1", server.http_port, timeout=10)
            conn.request("GET", f"/v1/sessions/{sid}/watch")
            r = conn.getresponse()
            self.assertEqual(r.status, 200)
            self.assertEqual(r.getheader("Cache-Control"), "no-cache")
            started = time.monotonic()
            beats = []
            while len(beats) < 3:
                line = r.fp.readline().decode()
                if line.startswith(": heartbeat"):
                    beats.append(time.monotonic() - started)
            conn.close()
            # A session with no estimate yet: nothing but heartbeats, about a second apart.
            self.assertGreater(beats[2] - beats[0], 1.5)
            self.assertLess(beats[2] - beats[0], 3.5)
        finally:
            server.stop()


class Readiness(unittest.TestCase):
    def test_readyz_follows_the_shared_store_and_healthz_the_process(self):
        pg = Postgres()
        server = start_server("--store", pg.uri)
        try:
            api = Http(server.http_port)
            status, _, body = api.request("GET", "/readyz")
            self.assertEqual((status, body), (200, {"status": "READY"}))
            pg.stop()
            status, _, body = api.request("GET", "/readyz")
            self.assertEqual((status, body["status"]), (503, "UNAVAILABLE"), body)
            self.assertIn("postgres", body["message"])
            status, _, body = api.request("GET", "/healthz")
            self.assertEqual((status, body), (200, {"status": "SERVING"}))
        finally:
            server.stop()
            pg.stop()


class BadRequests(unittest.TestCase):
    """Each answered with its status and a JSON error; the server healthy and the session as it
    was after every one."""

    @classmethod
    def setUpClass(cls):
        cls.server = start_server("--http-max-body-mb", "1", "--http-request-timeout-s", str(SLOW_CLIENT_TIMEOUT_S))
        cls.http = Http(cls.server.http_port)
        status, _, body = cls.http.request("POST", "/v1/sessions", {"config": {"flight_id": "kept"}})
        cls.sid = body["session"]["session_id"]
        ihdst, ins = flight("figure8")
        cls.first = read_batches(ihdst, ins)[0]
        status, _, body = cls.http.request("POST", f"/v1/sessions/{cls.sid}/batches", {"batch": batch_json(cls.first)})
        assert status == 200, body

    @classmethod
    def tearDownClass(cls):
        cls.server.stop()

    def session(self):
        status, _, body = self.http.request("GET", f"/v1/sessions/{self.sid}")
        self.assertEqual(status, 200)
        return body["session"]

    def check(self, method, path, expected_status, expected_code, message_part, **request):
        before = self.session()
        status, _, body = self.http.request(method, path, **request)
        self.assertEqual(status, expected_status, body)
        self.assertIsInstance(body, dict, body)
        self.assertEqual(body["status"], expected_code, body)
        self.assertEqual(body["code"], getattr(grpc.StatusCode, expected_code).value[0])
        self.assertIn(message_part, body["message"])
        self.assertEqual(self.http.request("GET", "/healthz")[0], 200)
        self.assertEqual(self.session(), before)

    def test_each_bad_request_gets_its_precise_answer(self):
        batches = f"/v1/sessions/{self.sid}/batches"
        second = batch_json(self.first)
        second["sequence"] = 2
        nan_batch = json.loads(json.dumps(second))
        nan_batch["ins"]["lat_deg"][3] = "NaN"
        cases = [
            ("malformed JSON", "POST", batches, 400, "INVALID_ARGUMENT", "proto3 JSON", {"raw": "{\"batch\": "}),
            ("unknown field", "POST", batches, 400, "INVALID_ARGUMENT", "Cannot find field",
             {"body": {"batch": second, "colour": 1}}),
            ("wrong type", "POST", batches, 400, "INVALID_ARGUMENT", "proto3 JSON",
             {"body": {"batch": {"sequence": "two"}}}),
            ("a NaN latitude", "POST", batches, 400, "INVALID_ARGUMENT", "lat_deg", {"body": {"batch": nan_batch}}),
            ("a body over --http-max-body-mb", "POST", batches, 413, "RESOURCE_EXHAUSTED", "larger than",
             {"raw": "{\"batch\": {\"ihdst\": {\"time_ns\": [" + ",".join(["1"] * 700000) + "]}}}"}),
            ("unknown route", "GET", "/v1/nowhere", 404, "NOT_FOUND", "no route", {}),
            ("a method the route lacks", "PATCH", f"/v1/sessions/{self.sid}", 405, "UNIMPLEMENTED",
             "not a method", {}),
            ("invalid UTF-8", "POST", "/v1/sessions", 400, "INVALID_ARGUMENT", "proto3 JSON",
             {"raw": b"{\"config\": {\"flight_id\": \"\xff\xfe\"}}"}),
            ("a path with ..", "GET", f"/v1/sessions/{self.sid}/../x", 404, "NOT_FOUND", "", {}),
            ("a path with %00", "GET", "/v1/sessions/a%00b", 400, "INVALID_ARGUMENT", "control byte", {}),
            ("a session id in the body that is not the path's", "POST", batches, 400, "INVALID_ARGUMENT",
             "the path names", {"body": {"session_id": "other", "batch": second}}),
            ("a page size that is not a number", "GET", "/v1/sessions?page_size=ten", 400, "INVALID_ARGUMENT",
             "page_size", {}),
        ]
        for name, method, path, status, code, part, request in cases:
            with self.subTest(name):
                self.check(method, path, status, code, part, **request)

    def test_huge_headers_and_a_slow_client_leave_the_server_serving(self):
        with socket.create_connection(("127.0.0.1", self.server.http_port), timeout=30) as s:
            s.sendall(b"GET /healthz HTTP/1.1\r\nHost: x\r\nX-Big: " + b"a" * 100_000 + b"\r\n\r\n")
            answer = s.recv(65536)
        self.assertTrue(answer == b"" or answer.split(b" ")[1] in (b"400", b"413", b"431"), answer[:80])
        # Headers a byte at a time: the server answers others meanwhile, and closes the slow
        # connection once it has gone --http-request-timeout-s without a whole request.
        slow = socket.create_connection(("127.0.0.1", self.server.http_port), timeout=30)
        started = time.monotonic()
        closed_after = None
        for n, c in enumerate(b"GET /healthz HTTP/1.1\r\nHost: x\r\nX-Slow: " + b"z" * 200):
            try:
                slow.send(bytes([c]))
            except OSError:
                closed_after = time.monotonic() - started
                break
            if n % 10 == 5:
                self.assertEqual(self.http.request("GET", "/healthz")[0], 200)
            time.sleep(0.1)
            if time.monotonic() - started > 4 * SLOW_CLIENT_TIMEOUT_S:
                break
        if closed_after is None:
            slow.settimeout(5)
            try:
                self.assertEqual(slow.recv(100), b"")  # closed by the server
            except ConnectionResetError:
                pass
            closed_after = time.monotonic() - started
        self.assertGreaterEqual(closed_after, SLOW_CLIENT_TIMEOUT_S - 0.5)
        self.assertLess(closed_after, 4 * SLOW_CLIENT_TIMEOUT_S + 5)
        slow.close()
        self.assertTrue(any("no whole request in" in line for line in self.server.log), self.server.log[-3:])


class Metrics(unittest.TestCase):
    def test_metrics_count_what_was_sent_and_the_calls_made(self):
        server = start_server()
        try:
            api = Http(server.http_port)
            ihdst, ins = flight("figure8")
            batches = read_batches(ihdst, ins)
            sid = api.request("POST", "/v1/sessions", {"config": {"flight_id": "counted"}})[2]["session"]["session_id"]
            for b in batches[:5]:
                self.assertEqual(api.request("POST", f"/v1/sessions/{sid}/batches", {"batch": batch_json(b)})[0], 200)
            for b in batches[5:]:
                server.stub.AppendBatch(pb.AppendBatchRequest(session_id=sid, batch=b), timeout=60)
            self.assertEqual(api.request("GET", "/v1/sessions/nosuch")[0], 404)
            # Streamed answers are counted once they end: the errors' CSV, and a watch of the
            # finalised session (its final estimate, then the end).
            self.assertEqual(api.request("POST", f"/v1/sessions/{sid}:finalize")[0], 200)
            self.assertEqual(api.request("GET", f"/v1/sessions/{sid}/attitude-errors",
                                         headers={"Accept": "text/csv"})[0], 200)
            self.assertEqual(api.request("GET", f"/v1/sessions/{sid}/watch")[0], 200)
            with self.assertRaises(grpc.RpcError):
                server.stub.GetSession(pb.GetSessionRequest(session_id="nosuch"), timeout=10)
            # A streamed answer is counted when the server lets go of it, a moment after the
            # client has read its last byte: scrape until the watch is counted (at most 5 s).
            deadline = time.monotonic() + 5
            while True:
                status, headers, text = api.request("GET", "/metrics")
                if 'route="/v1/sessions/{session_id}/watch"' in text or time.monotonic() > deadline:
                    break
                time.sleep(0.05)
            self.assertEqual(status, 200)
            self.assertTrue(headers["Content-Type"].startswith("text/plain; version=0.0.4"))
            families = {f.name: f for f in text_string_to_metric_families(text)}

            def value(family, sample_name, **labels):
                found = [s.value for s in families[family].samples
                         if s.name == sample_name and all(s.labels.get(k) == v for k, v in labels.items())]
                self.assertEqual(len(found), 1, (family, sample_name, labels))
                return found[0]

            sent_ihdst = sum(len(b.ihdst.time_ns) for b in batches)
            sent_ins = sum(len(b.ins.time_ns) for b in batches)
            self.assertEqual(value("starref_samples_ingested", "starref_samples_ingested_total", kind="ihdst"),
                             sent_ihdst)
            self.assertEqual(value("starref_samples_ingested", "starref_samples_ingested_total", kind="ins"), sent_ins)
            service = "starref.v1.StarrefService"
            self.assertEqual(value("grpc_server_handled", "grpc_server_handled_total", grpc_service=service,
                                   grpc_method="AppendBatch", grpc_code="OK"), len(batches) - 5)
            self.assertEqual(value("grpc_server_handled", "grpc_server_handled_total", grpc_service=service,
                                   grpc_method="GetSession", grpc_code="NotFound"), 1)
            self.assertEqual(value("grpc_server_started", "grpc_server_started_total", grpc_service=service,
                                   grpc_method="AppendBatch"), len(batches) - 5)
            self.assertEqual(value("http_requests", "http_requests_total", route="/v1/sessions/{session_id}/batches",
                                   code="200"), 5)
            self.assertEqual(value("http_requests", "http_requests_total", route="/v1/sessions/{session_id}",
                                   code="404"), 1)
            for route in ("/v1/sessions/{session_id}/attitude-errors", "/v1/sessions/{session_id}/watch",
                          "/v1/sessions/{session_id}:finalize"):
                self.assertEqual(value("http_requests", "http_requests_total", route=route, code="200"), 1, route)
            self.assertEqual(value("http_request_duration_seconds", "http_request_duration_seconds_count",
                                   route="/v1/sessions/{session_id}/attitude-errors"), 1)
            # Histograms well formed: cumulative buckets ending in +Inf equal to the count.
            for family in ("starref_batch_ack_seconds", "starref_store_commit_seconds", "grpc_server_handling_seconds"):
                buckets = [s for s in families[family].samples if s.name.endswith("_bucket")
                           and s.labels.get("grpc_method", "AppendBatch") == "AppendBatch"]
                counts = [s.value for s in buckets]
                self.assertEqual(counts, sorted(counts), family)
                self.assertEqual(buckets[-1].labels["le"], "+Inf")
                total = [s.value for s in families[family].samples if s.name.endswith("_count")
                         and s.labels.get("grpc_method", "AppendBatch") == "AppendBatch"]
                self.assertEqual(buckets[-1].value, total[0], family)
            self.assertEqual(value("starref_batch_ack_seconds", "starref_batch_ack_seconds_count"), len(batches))
            self.assertEqual(value("starref_sessions", "starref_sessions", state="finalized"), 1)
            self.assertGreater(value("process_resident_memory_bytes", "process_resident_memory_bytes"), 10e6)
            self.assertGreater(value("process_open_fds", "process_open_fds"), 3)
            self.assertGreater(value("starref_store_bytes", "starref_store_bytes"), 0)
            # Every series the sample Grafana dashboard (deploy/grafana-dashboard.json) plots exists.
            sample_names = {s.name for f in families.values() for s in f.samples}
            with open(os.path.join(SOURCE, "deploy", "grafana-dashboard.json")) as f:
                dashboard = json.load(f)
            plotted = {name for p in dashboard["panels"] for t in p["targets"]
                       for name in re.findall(r"\b((?:starref|grpc_server|http|process)_[a-z_]+)\b", t["expr"])}
            self.assertGreater(len(plotted), 10)
            self.assertEqual(plotted - sample_names, set())
            # No flight data in the metrics.
            self.assertNotIn(sid, text)
            self.assertNotIn("counted", text)
        finally:
            server.stop()


TOKENS = {"alice": ("writer", "alice-http-1"), "bob": ("writer", "bob-http-2"), "rita": ("reader", "rita-http-3")}


class Security(unittest.TestCase):
    @classmethod
    def setUpClass(cls):
        cls.tokens = tokens_file("http-tokens", TOKENS)
        cls.server = start_server("--tokens", cls.tokens)

    @classmethod
    def tearDownClass(cls):
        cls.server.stop()

    def as_(self, name):
        return Http(self.server.http_port, TOKENS[name][1] if name else None)

    def test_tokens_roles_and_ownership_as_on_grpc(self):
        status, _, body = self.as_(None).request("GET", "/v1/sessions")
        self.assertEqual((status, body["status"]), (401, "UNAUTHENTICATED"))
        status, _, body = Http(self.server.http_port, "not-a-token").request("GET", "/v1/sessions")
        self.assertEqual((status, body["status"]), (401, "UNAUTHENTICATED"))
        status, _, body = self.as_("rita").request("POST", "/v1/sessions", {"config": {"flight_id": "r"}})
        self.assertEqual((status, body["status"]), (403, "PERMISSION_DENIED"))
        status, _, body = self.as_("alice").request("POST", "/v1/sessions",
                                                    {"config": {"flight_id": "a", "readers": ["rita"]}})
        self.assertEqual(status, 200, body)
        sid = body["session"]["session_id"]
        status, _, body = self.as_("bob").request("GET", f"/v1/sessions/{sid}")
        self.assertEqual((status, body["status"]), (404, "NOT_FOUND"))
        self.assertEqual(self.as_("rita").request("GET", f"/v1/sessions/{sid}")[0], 200)
        status, _, body = self.as_("rita").request("POST", f"/v1/sessions/{sid}/batches",
                                                   {"batch": {"sequence": 1}})
        self.assertEqual((status, body["status"]), (403, "PERMISSION_DENIED"))
        # Health, readiness and metrics answer without a token.
        for path in ("/healthz", "/readyz", "/metrics"):
            self.assertEqual(self.as_(None).request("GET", path)[0], 200, path)

    def test_no_cors_headers_unless_origins_are_named(self):
        _, headers, _ = self.as_("alice").request("GET", "/v1/sessions", headers={"Origin": "https://evil.example"})
        self.assertNotIn("Access-Control-Allow-Origin", headers)
        server = start_server("--tokens", self.tokens, "--http-cors-origin", "https://ops.example")
        try:
            api = Http(server.http_port, TOKENS["alice"][1])
            _, headers, _ = api.request("GET", "/v1/sessions", headers={"Origin": "https://ops.example"})
            self.assertEqual(headers.get("Access-Control-Allow-Origin"), "https://ops.example")
            _, headers, _ = api.request("GET", "/v1/sessions", headers={"Origin": "https://evil.example"})
            self.assertNotIn("Access-Control-Allow-Origin", headers)
        finally:
            server.stop()

    def test_https_with_the_servers_certificate(self):
        pki = os.path.join(SCRATCH, "http-pki")
        os.makedirs(pki, exist_ok=True)
        subprocess.run(["openssl", "req", "-x509", "-newkey", "ec", "-pkeyopt", "ec_paramgen_curve:prime256v1", "-nodes",
                        "-keyout", "key.pem", "-out", "cert.pem", "-days", "2", "-subj", "/CN=localhost",
                        "-addext", "subjectAltName=IP:127.0.0.1"], check=True, capture_output=True, cwd=pki)
        server = start_server("--tokens", self.tokens, "--tls-cert", os.path.join(pki, "cert.pem"),
                              "--tls-key", os.path.join(pki, "key.pem"))
        try:
            context = ssl.create_default_context(cafile=os.path.join(pki, "cert.pem"))
            conn = http.client.HTTPSConnection("127.0.0.1", server.http_port, context=context, timeout=30)
            conn.request("GET", "/v1/sessions", headers={"Authorization": "Bearer " + TOKENS["alice"][1]})
            r = conn.getresponse()
            self.assertEqual(r.status, 200)
            self.assertEqual(json.loads(r.read()), {"sessions": [], "next_page_token": ""})
            conn.close()
            # Plaintext to the TLS port gets no answer.
            with self.assertRaises((http.client.HTTPException, ConnectionError, OSError)):
                plain = http.client.HTTPConnection("127.0.0.1", server.http_port, timeout=5)
                plain.request("GET", "/healthz")
                plain.getresponse().read()
        finally:
            server.stop()

    def test_sse_watchers_count_against_the_principals_watch_limit(self):
        server = start_server("--tokens", self.tokens, "--max-watches-per-principal", "1")
        try:
            alice = Http(server.http_port, TOKENS["alice"][1])
            sid = alice.request("POST", "/v1/sessions", {"config": {"flight_id": "w"}})[2]["session"]["session_id"]
            first = http.client.HTTPConnection("127.0.0.1", server.http_port, timeout=30)
            first.request("GET", f"/v1/sessions/{sid}/watch", headers={"Authorization": "Bearer " + TOKENS["alice"][1]})
            self.assertEqual(first.getresponse().status, 200)
            status, headers, body = alice.request("GET", f"/v1/sessions/{sid}/watch")
            self.assertEqual((status, body["status"]), (429, "RESOURCE_EXHAUSTED"), body)
            self.assertIn("--max-watches-per-principal", body["message"])
            self.assertIn("Retry-After", headers)
            first.close()
        finally:
            server.stop()

    def test_an_address_off_loopback_needs_tls_and_tokens(self):
        for extra, needs in (([], "--tokens"), (["--tokens", self.tokens], "--tls-cert")):
            server = Server("--http-listen", "0.0.0.0:0", *extra, wait=False)
            code, out = server.failure()
            self.assertEqual(code, 1, out)
            self.assertIn("--http-listen 0.0.0.0:0 is not loopback", out)
            self.assertIn(needs, out)


if __name__ == "__main__":
    harness.main()
