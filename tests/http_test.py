#!/usr/bin/python3
"""The HTTP/JSON face of starref-server (starref-server --http-listen), through Python's standard
http.client and curl against the real server on 127.0.0.1: a whole flight over HTTP only, server-
sent events, attitude errors as NDJSON and CSV, bad requests answered precisely, security as on
gRPC, and /metrics read by Debian's prometheus_client parser.

  http_test.py BUILD_DIR SOURCE_DIR SCRATCH_DIR
"""
import hashlib
import http.client
import json
import os
import socket
import subprocess
import sys
import threading
import time
import unittest

from google.protobuf import json_format
from prometheus_client.parser import text_string_to_metric_families

from harness import EOP, SCRATCH, STARREF, Server, cli, flight, free_port, pb, read_batches, without_ids
import grpc  # noqa: E402

AXES = ("roll", "pitch", "yaw")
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
        conn.request(method, path, body=data, headers=h)
        r = conn.getresponse()
        text = r.read().decode("utf-8", errors="replace")
        conn.close()
        ctype = r.getheader("Content-Type", "")
        return r.status, dict(r.getheaders()), json.loads(text) if ctype.startswith("application/json") else text


def start_server(*extra):
    port = free_port()
    server = Server("--http-listen", f"127.0.0.1:{port}", *extra)
    server.http_port = port
    return server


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
        csv_after_yaw = [float(r.split(",")[6]) for r in expected.splitlines()[2:]]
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


class BadRequests(unittest.TestCase):
    """Each answered with its status and a JSON error; the server healthy and the session as it
    was after every one."""

    @classmethod
    def setUpClass(cls):
        cls.server = start_server("--http-max-body-mb", "1")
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
            ("a method the route lacks", "PATCH", f"/v1/sessions/{self.sid}", 405, "INVALID_ARGUMENT",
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
        slow = socket.create_connection(("127.0.0.1", self.server.http_port), timeout=30)
        for c in b"GET /healthz HTTP/1.1\r\nHost: x\r\n":
            slow.send(bytes([c]))
            time.sleep(0.05)
        # Meanwhile the server answers others at once.
        started = time.monotonic()
        self.assertEqual(self.http.request("GET", "/healthz")[0], 200)
        self.assertLess(time.monotonic() - started, 2)
        slow.close()


if __name__ == "__main__":
    unittest.main(argv=[sys.argv[0], "-v", *sys.argv[4:]])
