#!/usr/bin/python3
"""Hostile input against the real server on 127.0.0.1, each attack with the answer it must get,
and the server still serving after it: what a request can make the server hold before it is
authenticated is bounded, cross-site requests to an open server are refused, the HTTP framing
rules of RFC 9110/9112 hold, and what a client sent cannot break a message or a log line.
The memory each attack costs is measured by bench/hostile_rss.py (not here: the sanitizer build
inflates RSS).

  hostile_test.py BUILD_DIR SOURCE_DIR SCRATCH_DIR
"""
import http.client
import json
import re
import select
import socket
import threading
import time
import unittest

import harness
from harness import Server, pb, tokens_file
import grpc  # noqa: E402

TOKEN = "hostile-test-token"
BODY_LIMIT_MB = 1


def raw_exchange(port, request, timeout=30):
    """Sends `request` bytes and reads until the server closes or `timeout`: (status, headers, body)."""
    with socket.create_connection(("127.0.0.1", port), timeout=timeout) as s:
        s.sendall(request)
        return read_answer(s)


def read_answer(s):
    data = b""
    while b"\r\n\r\n" not in data:
        chunk = s.recv(65536)
        if not chunk:
            break
        data += chunk
    head, _, rest = data.partition(b"\r\n\r\n")
    if not head:
        return None, {}, b""
    lines = head.decode("latin-1").split("\r\n")
    status = int(lines[0].split(" ")[1])
    headers = {k.strip().lower(): v.strip() for k, _, v in (l.partition(":") for l in lines[1:])}
    length = int(headers.get("content-length", "0"))
    while len(rest) < length:
        chunk = s.recv(65536)
        if not chunk:
            break
        rest += chunk
    return status, headers, rest[:length]


def send_until_answered(s, pieces):
    """Sends the pieces one by one until the server's answer is there to read: the bytes sent."""
    sent = 0
    for piece in pieces:
        if select.select([s], [], [], 0)[0]:
            break
        try:
            s.sendall(piece)
        except OSError:
            break
        sent += len(piece)
        # The answer to what was sent so far, if the server has one, is read before sending more.
        if select.select([s], [], [], 0.01)[0]:
            break
    return sent


def error_of(body):
    """The JSON error of an answer: it must parse, whatever the request held."""
    return json.loads(body.decode("utf-8"))


class Bounds(unittest.TestCase):
    """On a server with tokens: nothing is read past the bounds before the token is checked."""

    @classmethod
    def setUpClass(cls):
        tokens = tokens_file("hostile-tokens", {"station": ("writer", TOKEN)})
        cls.server = Server("--http-listen", "127.0.0.1:0", "--tokens", tokens,
                            "--http-max-body-mb", str(BODY_LIMIT_MB))
        cls.port = cls.server.http_port

    @classmethod
    def tearDownClass(cls):
        cls.server.stop()

    def assertServing(self):
        status, _, body = raw_exchange(self.port, b"GET /healthz HTTP/1.1\r\nHost: x\r\nConnection: close\r\n\r\n")
        self.assertEqual(status, 200, body)

    def test_many_header_fields_of_8_kib_each_get_431_after_64_kib(self):
        # Up to 50 MB offered, 8 KiB a field: the answer comes once the head passes 64 KiB.
        with socket.create_connection(("127.0.0.1", self.port), timeout=30) as s:
            s.sendall(b"GET /healthz HTTP/1.1\r\nHost: x\r\n")
            sent = send_until_answered(s, (b"X-Filler: " + b"a" * 8192 + b"\r\n" for _ in range(6100)))
            status, _, body = read_answer(s)
        self.assertEqual(status, 431, body)
        self.assertIn("header fields pass 65536 bytes", error_of(body)["message"])
        self.assertLess(sent, 256 << 10)  # refused within a few fields of the limit
        self.assertServing()

    def test_101_small_header_fields_get_431(self):
        fields = b"".join(b"X-F%d: 1\r\n" % i for i in range(101))
        status, _, body = raw_exchange(self.port, b"GET /healthz HTTP/1.1\r\nHost: x\r\n" + fields + b"\r\n")
        self.assertEqual(status, 431, body)
        self.assertIn("at most 100", error_of(body)["message"])
        self.assertServing()

    def test_a_chunked_body_past_the_limit_gets_413_as_it_arrives(self):
        # 250 MiB offered in 1 MiB chunks with a valid token: refused once past 1 MiB.
        with socket.create_connection(("127.0.0.1", self.port), timeout=30) as s:
            s.sendall(b"POST /v1/sessions HTTP/1.1\r\nHost: x\r\nAuthorization: Bearer " + TOKEN.encode() +
                      b"\r\nContent-Type: application/json\r\nTransfer-Encoding: chunked\r\n\r\n")
            chunk = b"%x\r\n" % (256 << 10) + b" " * (256 << 10) + b"\r\n"
            sent = send_until_answered(s, (chunk for _ in range(1000)))
            status, _, body = read_answer(s)
        self.assertEqual(status, 413, body)
        self.assertIn("larger than 1048576 bytes", error_of(body)["message"])
        self.assertLess(sent, 4 << 20)  # refused within a few chunks of the limit, not at 250 MiB
        self.assertServing()

    def test_a_large_body_without_a_token_gets_401_before_it_is_read(self):
        # A body within the limit, declared, no token: 401 while the body is still to come (only
        # its first 1,000 bytes are sent). Past the limit, its declared length alone gets 413.
        with socket.create_connection(("127.0.0.1", self.port), timeout=30) as s:
            s.sendall(b"POST /v1/convert-reference HTTP/1.1\r\nHost: x\r\nContent-Type: application/json\r\n"
                      b"Content-Length: 1000000\r\n\r\n" + b" " * 1000)
            status, _, body = read_answer(s)
        self.assertEqual(status, 401, body)
        self.assertEqual(error_of(body)["status"], "UNAUTHENTICATED")
        status, _, body = raw_exchange(self.port, b"POST /v1/convert-reference HTTP/1.1\r\nHost: x\r\n"
                                                  b"Content-Type: application/json\r\nContent-Length: 104857600\r\n\r\n")
        self.assertEqual(status, 413, body)
        self.assertServing()

    def test_fifty_connections_at_once_are_all_accepted_at_once(self):
        # The listen backlog is the system's (SOMAXCONN), not 5.
        took, lock = [], threading.Lock()

        def connect():
            start = time.monotonic()
            status, _, _ = raw_exchange(self.port, b"GET /healthz HTTP/1.1\r\nHost: x\r\nConnection: close\r\n\r\n")
            with lock:
                took.append((status, time.monotonic() - start))

        threads = [threading.Thread(target=connect) for _ in range(50)]
        for t in threads:
            t.start()
        for t in threads:
            t.join()
        self.assertEqual([s for s, _ in took], [200] * 50)
        # A connection left in a backlog of 5 waits for the client's SYN retry, a second.
        self.assertLess(max(t for _, t in took), 0.9, sorted(t for _, t in took)[-5:])


class Guessing(unittest.TestCase):
    """Wrong tokens as fast as a client can send them, over both faces from one address."""

    def test_guesses_are_throttled_counted_and_logged_briefly_and_a_working_station_goes_on(self):
        tokens = tokens_file("guess-tokens", {"station": ("writer", TOKEN)})
        server = Server("--http-listen", "127.0.0.1:0", "--tokens", tokens)
        try:
            def http_get(token):
                conn = http.client.HTTPConnection("127.0.0.1", server.http_port, timeout=30)
                conn.request("GET", "/v1/sessions", headers={"Authorization": "Bearer " + token})
                r = conn.getresponse()
                r.read()
                conn.close()
                return r.status, r.getheader("Retry-After")

            self.assertEqual(http_get(TOKEN)[0], 200)  # the station, working before the attack
            answers = [http_get(f"guess-{i}") for i in range(200)]
            statuses = [a[0] for a in answers]
            self.assertEqual(statuses[:20], [401] * 20)  # the burst
            self.assertGreater(statuses.count(429), 150)
            self.assertTrue(all(a[1] is not None and int(a[1]) >= 1 for a in answers if a[0] == 429))
            # gRPC from the same address shares the allowance.
            meta = [("authorization", "Bearer guess-grpc")]
            with self.assertRaises(grpc.RpcError) as ctx:
                server.stub.ListSessions(pb.ListSessionsRequest(), metadata=meta, timeout=10)
            self.assertEqual(ctx.exception.code(), grpc.StatusCode.RESOURCE_EXHAUSTED)
            self.assertIn("retry in", ctx.exception.details())
            # The station goes on, on both faces.
            self.assertEqual(http_get(TOKEN)[0], 200)
            server.stub.ListSessions(pb.ListSessionsRequest(), metadata=[("authorization", "Bearer " + TOKEN)],
                                     timeout=10)
            # A few lines, never a token; every refusal counted by cause.
            logged = [l for l in server.log if "authentication:" in l]
            self.assertLessEqual(len(logged), 3, logged)
            self.assertFalse([l for l in server.log if re.search(r"guess-(\d|grpc)", l)])
            conn = http.client.HTTPConnection("127.0.0.1", server.http_port, timeout=30)
            conn.request("GET", "/metrics")
            metrics = conn.getresponse().read().decode()
            conn.close()
            counted = {line.split("{")[1].split("}")[0]: float(line.rsplit(" ", 1)[1])
                       for line in metrics.splitlines() if line.startswith("starref_auth_failures_total{")}
            self.assertEqual(counted.get('cause="unknown_token"'), 20.0, counted)
            self.assertEqual(counted.get('cause="throttled"'), statuses.count(429) + 1, counted)
        finally:
            server.stop()


class Framing(unittest.TestCase):
    """RFC 9110/9112 where they say what a server must do."""

    @classmethod
    def setUpClass(cls):
        cls.server = Server("--http-listen", "127.0.0.1:0")
        cls.port = cls.server.http_port

    @classmethod
    def tearDownClass(cls):
        cls.server.stop()

    def answer(self, request):
        return raw_exchange(self.port, request)

    def test_two_different_content_lengths_get_400(self):
        status, _, body = self.answer(b"POST /v1/sessions HTTP/1.1\r\nHost: 127.0.0.1\r\nContent-Type: application/json"
                                      b"\r\nContent-Length: 2\r\nContent-Length: 3\r\n\r\n{}")
        self.assertEqual(status, 400, body)
        error_of(body)

    def test_a_negative_content_length_gets_400(self):
        status, _, body = self.answer(b"POST /v1/sessions HTTP/1.1\r\nHost: 127.0.0.1\r\n"
                                      b"Content-Type: application/json\r\nContent-Length: -5\r\n\r\n")
        self.assertEqual(status, 400, body)

    def test_http_1_1_without_host_gets_400_and_1_0_without_host_is_answered(self):
        status, _, body = self.answer(b"GET /healthz HTTP/1.1\r\n\r\n")
        self.assertEqual(status, 400, body)
        self.assertIn("Host", error_of(body)["message"])
        status, _, body = self.answer(b"GET /healthz HTTP/1.1\r\nHost: 127.0.0.1\r\nHost: 127.0.0.1\r\n\r\n")
        self.assertEqual(status, 400, body)
        status, _, _ = self.answer(b"GET /healthz HTTP/1.0\r\n\r\n")
        self.assertEqual(status, 200)

    def test_a_method_a_route_lacks_gets_405_with_allow_and_unimplemented(self):
        status, headers, body = self.answer(b"PUT /v1/sessions HTTP/1.1\r\nHost: 127.0.0.1\r\nConnection: close\r\n\r\n")
        self.assertEqual(status, 405, body)
        self.assertEqual(headers["allow"], "POST, GET")
        self.assertEqual(error_of(body)["status"], "UNIMPLEMENTED")

    def test_what_the_path_holds_comes_back_escaped_in_valid_json(self):
        # CR LF and bytes that are not UTF-8, percent-encoded in the path.
        status, _, body = self.answer(b"GET /v1/nowhere%0D%0ASet-Cookie:%20a%FF%FE HTTP/1.1\r\nHost: 127.0.0.1\r\n"
                                      b"Connection: close\r\n\r\n")
        self.assertEqual(status, 404, body)
        message = error_of(body)["message"]
        self.assertIn("\\x0D\\x0ASet-Cookie: a\\xFF\\xFE", message)
        self.assertNotIn("\r", message)
        self.assertNotIn("\n", message)


class CrossSite(unittest.TestCase):
    """An open server (loopback, no --tokens): a page of another site in a browser on this machine
    must not drive it — no simple POST, no foreign Origin, no rebound Host name."""

    @classmethod
    def setUpClass(cls):
        cls.server = Server("--http-listen", "127.0.0.1:0")
        cls.port = cls.server.http_port
        cls.own = f"127.0.0.1:{cls.port}"

    @classmethod
    def tearDownClass(cls):
        cls.server.stop()

    def post(self, path, body, headers):
        conn = http.client.HTTPConnection("127.0.0.1", self.port, timeout=30)
        conn.request("POST", path, body=body, headers=headers)
        r = conn.getresponse()
        text = r.read()
        conn.close()
        return r.status, error_of(text) if text else None

    def sessions(self):
        conn = http.client.HTTPConnection("127.0.0.1", self.port, timeout=30)
        conn.request("GET", "/v1/sessions")
        listed = json.loads(conn.getresponse().read()).get("sessions", [])
        conn.close()
        return len(listed)

    def test_a_simple_cross_site_post_is_refused_and_changes_nothing(self):
        before = self.sessions()
        status, body = self.post("/v1/sessions", "{}", {"Content-Type": "text/plain",
                                                        "Origin": "https://evil.example"})
        self.assertIn(status, (403, 415), body)
        status, body = self.post("/v1/sessions", "{}", {"Content-Type": "text/plain"})
        self.assertEqual(status, 415, body)
        self.assertIn("-H 'Content-Type: application/json'", body["message"])
        status, body = self.post("/v1/sessions", "{}", {"Content-Type": "application/json",
                                                        "Origin": "https://evil.example"})
        self.assertEqual(status, 403, body)
        self.assertIn("--http-allowed-origins", body["message"])
        self.assertEqual(self.sessions(), before)

    def test_a_rebound_host_name_is_refused(self):
        status, _, body = raw_exchange(self.port, b"GET /v1/sessions HTTP/1.1\r\nHost: evil.example\r\n"
                                                  b"Connection: close\r\n\r\n")
        self.assertEqual(status, 403, body)
        self.assertIn("--http-allowed-hosts", error_of(body)["message"])
        status, _, body = raw_exchange(self.port, b"GET /v1/sessions HTTP/1.1\r\nHost: evil.example:%d\r\n"
                                                  b"Connection: close\r\n\r\n" % self.port)
        self.assertEqual(status, 403, body)

    def test_its_own_pages_and_local_tools_are_answered(self):
        for host in (self.own, f"localhost:{self.port}", f"LOCALHOST:{self.port}"):
            status, body = self.post("/v1/sessions", '{"config": {"flight_id": "own"}}',
                                     {"Content-Type": "application/json; charset=utf-8", "Host": host,
                                      "Origin": f"http://{host}"})
            self.assertEqual(status, 200, (host, body))
        # An empty POST needs no content type (curl -X POST …:finalize).
        conn = http.client.HTTPConnection("127.0.0.1", self.port, timeout=30)
        conn.request("POST", "/v1/sessions", headers={"Content-Length": "0"})
        self.assertEqual(conn.getresponse().status, 200)
        conn.close()


class AllowedLists(unittest.TestCase):
    def test_listed_hosts_and_origins_are_answered_and_others_refused(self):
        server = Server("--http-listen", "127.0.0.1:0", "--http-allowed-hosts", "starref.example:8444",
                        "--http-allowed-origins", "https://dashboard.example")
        try:
            def get(host, origin=None):
                extra = b"Origin: " + origin.encode() + b"\r\n" if origin else b""
                return raw_exchange(server.http_port, b"GET /v1/sessions HTTP/1.1\r\nHost: " + host.encode() +
                                    b"\r\n" + extra + b"Connection: close\r\n\r\n")[0]
            self.assertEqual(get("starref.example:8444"), 200)
            self.assertEqual(get("starref.example:8444", "https://starref.example:8444"), 200)
            self.assertEqual(get("starref.example:8444", "https://dashboard.example"), 200)
            self.assertEqual(get("starref.example:8444", "https://other.example"), 403)
            self.assertEqual(get(f"127.0.0.1:{server.http_port}"), 403)  # the list replaces the defaults
        finally:
            server.stop()


if __name__ == "__main__":
    harness.main()
