#!/usr/bin/python3
"""Security of starref-server: TLS and mTLS, bearer tokens against SHA-256 hashes,
per-session authorisation, and the rules for addresses that are not loopback.

  security_test.py BUILD_DIR SOURCE_DIR SCRATCH_DIR

Certificates are made here with the openssl command line (a throw-away CA, a server certificate
for 127.0.0.1, a client certificate, and a second CA that signed nothing of ours).
"""
import hashlib
import json
import os
import signal
import subprocess
import time
import unittest

import harness
from harness import EOP, SCRATCH, Server, cli, flight, pb, pb_grpc, read_batches, without_ids
import grpc  # noqa: E402

PKI = os.path.join(SCRATCH, "pki")
TOKENS = {"alice": ("writer", "alice-secret-1"), "bob": ("writer", "bob-secret-2"),
          "rita": ("reader", "rita-secret-3"), "rex": ("reader", "rex-secret-4"), "ada": ("admin", "ada-secret-5"),
          "flo": ("writer", "flo-secret-7")}


def openssl(*args):
    subprocess.run(["openssl", *args], check=True, capture_output=True, cwd=PKI)


def make_pki():
    os.makedirs(PKI, exist_ok=True)
    ec = ["-newkey", "ec", "-pkeyopt", "ec_paramgen_curve:prime256v1", "-nodes"]
    for ca in ("ca", "other-ca"):
        openssl("req", "-x509", *ec, "-keyout", f"{ca}.key", "-out", f"{ca}.pem", "-days", "2",
                "-subj", f"/CN=starref test {ca}")
    with open(os.path.join(PKI, "server.ext"), "w") as f:
        f.write("subjectAltName=IP:127.0.0.1,DNS:localhost\n")
    for name, ext in (("server", ["-extfile", "server.ext"]), ("client", [])):
        openssl("req", *ec, "-keyout", f"{name}.key", "-out", f"{name}.csr", "-subj", f"/CN=starref {name}")
        openssl("x509", "-req", "-in", f"{name}.csr", "-CA", "ca.pem", "-CAkey", "ca.key", "-CAcreateserial",
                "-out", f"{name}.pem", "-days", "2", *ext)


def pki(name):
    return os.path.join(PKI, name)


def read(name):
    with open(pki(name), "rb") as f:
        return f.read()


def write_tokens(path, names):
    with open(path, "w") as f:
        f.write("# PRINCIPAL ROLE SHA256HEX\n")
        for n in names:
            role, token = TOKENS[n]
            f.write(f"{n} {role} {hashlib.sha256(token.encode()).hexdigest()}\n")


def auth(name):
    return [("authorization", "Bearer " + TOKENS[name][1])]


def code_of(call, *args, **kwargs):
    try:
        call(*args, **kwargs)
    except grpc.RpcError as e:
        return e.code()
    return grpc.StatusCode.OK


class TokensAndRoles(unittest.TestCase):
    @classmethod
    def setUpClass(cls):
        make_pki()
        cls.tokens = os.path.join(SCRATCH, "tokens")
        write_tokens(cls.tokens, ["alice", "bob", "rita", "rex", "ada"])
        cls.server = Server("--tls-cert", pki("server.pem"), "--tls-key", pki("server.key"), "--tokens", cls.tokens)
        creds = grpc.ssl_channel_credentials(root_certificates=read("ca.pem"))
        cls.channel = grpc.secure_channel(cls.server.address, creds)
        cls.stub = pb_grpc.StarrefServiceStub(cls.channel)

    @classmethod
    def tearDownClass(cls):
        cls.channel.close()
        cls.server.stop()

    def create(self, who, **config):
        return self.stub.CreateSession(pb.CreateSessionRequest(config=pb.SessionConfig(**config)), timeout=10,
                                       metadata=auth(who)).session

    def stream(self, who, sid, batches):
        def requests():
            yield pb.StreamSamplesRequest(open=pb.StreamOpen(session_id=sid))
            for b in batches:
                yield pb.StreamSamplesRequest(batch=b)
        return list(self.stub.StreamSamples(requests(), timeout=60, metadata=auth(who)))

    def test_no_token_or_a_wrong_one_is_unauthenticated_and_health_needs_none(self):
        req = pb.CreateSessionRequest(config=pb.SessionConfig(flight_id="x"))
        self.assertEqual(code_of(self.stub.CreateSession, req, timeout=10), grpc.StatusCode.UNAUTHENTICATED)
        for bad in ("Bearer not-a-token", "Basic YWxpY2U=", "Bearer " + TOKENS["alice"][1] + "x"):
            self.assertEqual(code_of(self.stub.CreateSession, req, timeout=10, metadata=[("authorization", bad)]),
                             grpc.StatusCode.UNAUTHENTICATED, bad)
        self.assertEqual(code_of(self.stub.ListSessions, pb.ListSessionsRequest(), timeout=10),
                         grpc.StatusCode.UNAUTHENTICATED)
        check = self.channel.unary_unary("/grpc.health.v1.Health/Check", request_serializer=lambda x: x,
                                         response_deserializer=lambda x: x)
        self.assertEqual(check(b"", timeout=5), b"\x08\x01")  # SERVING, without a token

    def test_sessions_belong_to_their_owner_and_the_readers_it_lists(self):
        ihdst, ins = flight("yaw-only")
        batches = read_batches(ihdst, ins, per_batch=500)
        mine = self.create("alice", flight_id="alice-flight", readers=["rita"])
        self.assertEqual(mine.config.owner, "alice")
        sid = mine.session_id
        # A reader may not create or write, even to a session it may read.
        self.assertEqual(code_of(self.create, "rita", flight_id="r"), grpc.StatusCode.PERMISSION_DENIED)
        self.assertEqual(code_of(self.stream, "rita", sid, batches[:1]), grpc.StatusCode.PERMISSION_DENIED)
        # Another writer, and a reader not listed, see nothing: NOT_FOUND like a session that does not exist.
        missing = "s0000099999-0000000000000000"
        for who in ("bob", "rex"):
            for call, req in ((self.stub.GetSession, pb.GetSessionRequest(session_id=sid)),
                              (self.stub.GetSummary, pb.GetSummaryRequest(session_id=sid)),
                              (self.stub.DeleteSession, pb.DeleteSessionRequest(session_id=sid)),
                              (self.stub.FinalizeSession, pb.FinalizeSessionRequest(session_id=sid))):
                with self.assertRaises(grpc.RpcError) as e:
                    call(req, timeout=10, metadata=auth(who))
                self.assertEqual(e.exception.code(), grpc.StatusCode.NOT_FOUND, (who, call))
                self.assertEqual(e.exception.details(), f'session_id = "{sid}"; no such session')
            with self.assertRaises(grpc.RpcError) as e:
                next(self.stub.WatchSession(pb.WatchSessionRequest(session_id=sid), timeout=10, metadata=auth(who)))
            self.assertEqual(e.exception.code(), grpc.StatusCode.NOT_FOUND)
            self.assertEqual(code_of(self.stream, who, sid, batches[:1]), grpc.StatusCode.NOT_FOUND)
        with self.assertRaises(grpc.RpcError) as e:
            self.stub.GetSession(pb.GetSessionRequest(session_id=missing), timeout=10, metadata=auth("bob"))
        self.assertEqual(e.exception.details(), f'session_id = "{missing}"; no such session')

        self.stream("alice", sid, batches)
        watch = self.stub.WatchSession(pb.WatchSessionRequest(session_id=sid), timeout=10, metadata=auth("rita"))
        self.assertGreater(next(watch).epochs.paired, 0)
        watch.cancel()
        summary = self.stub.FinalizeSession(pb.FinalizeSessionRequest(session_id=sid), timeout=60,
                                            metadata=auth("alice")).summary
        self.assertEqual(self.stub.GetSummary(pb.GetSummaryRequest(session_id=sid), timeout=10,
                                              metadata=auth("rita")).summary, summary)
        self.assertEqual(code_of(self.stub.DeleteSession, pb.DeleteSessionRequest(session_id=sid), timeout=10,
                                 metadata=auth("rita")), grpc.StatusCode.PERMISSION_DENIED)

        bobs = self.create("bob", flight_id="bob-flight").session_id
        listed = lambda who: {s.session_id for s in self.stub.ListSessions(
            pb.ListSessionsRequest(page_size=1), timeout=10, metadata=auth(who)).sessions} | set(
            s.session_id for s in self.all_pages(who))
        self.assertIn(sid, listed("ada"))
        self.assertIn(bobs, listed("ada"))
        self.assertNotIn(sid, listed("bob"))
        self.assertIn(bobs, listed("bob"))
        self.assertIn(sid, listed("rita"))
        self.assertNotIn(bobs, listed("rita"))
        self.assertEqual(listed("rex"), set())
        # An admin reads and deletes everything, but does not write.
        self.assertEqual(code_of(self.stream, "ada", bobs, batches[:1]), grpc.StatusCode.PERMISSION_DENIED)
        for s in (sid, bobs):
            self.stub.DeleteSession(pb.DeleteSessionRequest(session_id=s), timeout=10, metadata=auth("ada"))
        self.assertNotIn(sid, listed("ada"))

    def all_pages(self, who):
        token, out = "", []
        while True:
            page = self.stub.ListSessions(pb.ListSessionsRequest(page_size=1, page_token=token), timeout=10,
                                          metadata=auth(who))
            out.extend(page.sessions)
            token = page.next_page_token
            if not token:
                return out

    def test_the_command_line_client_over_tls_with_a_token(self):
        ihdst, ins = flight("yaw-only")
        token_file = os.path.join(SCRATCH, "alice.token")
        with open(token_file, "w") as f:
            f.write(TOKENS["alice"][1] + "\n")
        # yaw-only: VERDICT_NOT_OBSERVABLE, exit 3, through the server as offline.
        remote = json.loads(cli("submit", "--server", self.server.address, "--ca", pki("ca.pem"), "--token-file",
                                token_file, "--ihdst", ihdst, "--ins", ins, "--eop", EOP, exit_code=3).stdout)
        offline = json.loads(cli("estimate", "--ihdst", ihdst, "--ins", ins, "--eop", EOP, exit_code=3).stdout)
        self.assertEqual(without_ids(remote), offline)
        r = cli("sessions", "list", "--server", self.server.address, "--ca", pki("ca.pem"), check=False)
        self.assertNotEqual(r.returncode, 0)
        self.assertIn("UNAUTHENTICATED", r.stderr)

    def test_readers_given_on_the_command_line_may_watch_and_others_may_not(self):
        ihdst, ins = flight("figure8")
        tokens = {}
        for name in ("alice", "rex", "rita"):
            tokens[name] = os.path.join(SCRATCH, f"{name}.token")
            with open(tokens[name], "w") as f:
                f.write(TOKENS[name][1] + "\n")
        tls = ["--server", self.server.address, "--ca", pki("ca.pem")]
        summary = json.loads(cli("submit", *tls, "--token-file", tokens["alice"], "--ihdst", ihdst, "--ins", ins,
                                 "--eop", EOP, "--readers", "rex, ada").stdout)
        sid = summary["session_id"]
        watched = cli("watch", *tls, "--token-file", tokens["rex"], "--session", sid).stdout.splitlines()
        final = json.loads(watched[-1])
        self.assertTrue(final["final"])
        self.assertEqual(final["installation_error_deg"], summary["installation_error_deg"])
        r = cli("watch", *tls, "--token-file", tokens["rita"], "--session", sid, check=False)
        self.assertEqual(r.returncode, 1)
        self.assertIn("NOT_FOUND", r.stderr)
        r = cli("sessions", "get", sid, *tls, "--token-file", tokens["rex"])
        self.assertEqual(json.loads(r.stdout)["session_id"], sid)
        cli("sessions", "delete", sid, *tls, "--token-file", tokens["alice"])  # the other tests count rex's

    def test_sighup_rereads_the_tokens(self):
        carol = ("writer", "carol-secret-6")
        TOKENS["carol"] = carol
        self.assertEqual(code_of(self.create, "carol", flight_id="c"), grpc.StatusCode.UNAUTHENTICATED)
        write_tokens(self.tokens, ["alice", "bob", "rita", "rex", "ada", "carol"])
        self.server.proc.send_signal(signal.SIGHUP)
        deadline = time.monotonic() + 10
        while not any("SIGHUP: 6 tokens" in l for l in self.server.log) and time.monotonic() < deadline:
            time.sleep(0.05)
        self.assertEqual(self.create("carol", flight_id="c").config.owner, "carol")
        # A broken file is refused and the tokens in force stay.
        with open(self.tokens, "a") as f:
            f.write("mallory superuser 00\n")
        self.server.proc.send_signal(signal.SIGHUP)
        deadline = time.monotonic() + 10
        while not any("kept the previous tokens" in l for l in self.server.log) and time.monotonic() < deadline:
            time.sleep(0.05)
        self.assertTrue(any("kept the previous tokens" in l and "superuser" in l for l in self.server.log))
        self.assertEqual(self.create("carol", flight_id="c2").config.owner, "carol")


class Transport(unittest.TestCase):
    @classmethod
    def setUpClass(cls):
        make_pki()

    def probe(self, address, creds):
        channel = grpc.secure_channel(address, creds) if creds else grpc.insecure_channel(address)
        try:
            code = code_of(pb_grpc.StarrefServiceStub(channel).ListSessions, pb.ListSessionsRequest(), timeout=5)
        finally:
            channel.close()
        return code

    def test_plaintext_and_foreign_ca_clients_fail_and_mtls_needs_a_certificate(self):
        tls = Server("--tls-cert", pki("server.pem"), "--tls-key", pki("server.key"))
        try:
            self.assertEqual(self.probe(tls.address, None), grpc.StatusCode.UNAVAILABLE)
            self.assertEqual(self.probe(tls.address, grpc.ssl_channel_credentials(read("other-ca.pem"))),
                             grpc.StatusCode.UNAVAILABLE)
            self.assertEqual(self.probe(tls.address, grpc.ssl_channel_credentials(read("ca.pem"))), grpc.StatusCode.OK)
        finally:
            tls.stop()
        mtls = Server("--tls-cert", pki("server.pem"), "--tls-key", pki("server.key"), "--client-ca", pki("ca.pem"))
        try:
            self.assertEqual(self.probe(mtls.address, grpc.ssl_channel_credentials(read("ca.pem"))),
                             grpc.StatusCode.UNAVAILABLE)
            with_cert = grpc.ssl_channel_credentials(read("ca.pem"), read("client.key"), read("client.pem"))
            self.assertEqual(self.probe(mtls.address, with_cert), grpc.StatusCode.OK)
            r = cli("sessions", "list", "--server", mtls.address, "--ca", pki("ca.pem"), "--cert", pki("client.pem"),
                    "--key", pki("client.key"), check=False)
            self.assertEqual(r.returncode, 0, r.stderr)
        finally:
            mtls.stop()

    def test_addresses_that_are_not_loopback_need_tls_and_tokens(self):
        # Refused before listening, so nothing is opened beyond loopback.
        code, out = Server("--listen", "0.0.0.0:0", wait=False).failure()
        self.assertEqual(code, 1)
        self.assertIn("--insecure", out)
        code, out = Server("--listen", "0.0.0.0:0", "--insecure", wait=False).failure()
        self.assertEqual(code, 1)
        self.assertIn("--tokens", out)
        bad = os.path.join(SCRATCH, "bad-tokens")
        with open(bad, "w") as f:
            f.write("# comment\nalice writer " + "a" * 64 + "\nbob pilot " + "b" * 64 + "\n")
        code, out = Server("--tokens", bad, wait=False).failure()
        self.assertEqual(code, 1)
        self.assertIn(bad + ":3", out)
        self.assertIn("pilot", out)

    def test_an_open_server_says_so(self):
        server = Server()
        try:
            self.assertTrue(any("OPEN ACCESS" in l for l in server.log), server.log)
        finally:
            server.stop()


class Limits(unittest.TestCase):
    """Per principal: sessions, open streams, samples per second."""
    RATE = 20000

    @classmethod
    def setUpClass(cls):
        tokens = os.path.join(SCRATCH, "limit-tokens")
        write_tokens(tokens, ["alice", "bob", "flo"])
        cls.server = Server("--tokens", tokens, "--max-sessions-per-principal", "3", "--max-streams-per-principal", "1",
                            "--max-watches-per-principal", "1", "--max-samples-per-second", str(cls.RATE))
        cls.stub = cls.server.stub
        cls.batches = read_batches(*flight("figure8"), per_batch=100)

    @classmethod
    def tearDownClass(cls):
        cls.server.stop()

    def create(self, who):
        return self.stub.CreateSession(pb.CreateSessionRequest(config=pb.SessionConfig(flight_id=who)), timeout=10,
                                       metadata=auth(who)).session.session_id

    def test_sessions_and_open_streams_per_principal(self):
        a = [self.create("alice") for _ in range(2)]
        with self.assertRaises(grpc.RpcError) as e:
            [self.create("alice") for _ in range(2)]
        self.assertEqual(e.exception.code(), grpc.StatusCode.RESOURCE_EXHAUSTED)
        self.assertIn("--max-sessions-per-principal", e.exception.details())
        b = self.create("bob")  # another principal is not held back

        import queue
        import threading
        held = queue.Queue()

        def requests(sid, wait):
            yield pb.StreamSamplesRequest(open=pb.StreamOpen(session_id=sid))
            wait.get()  # keep the stream open until told

        first = self.stub.StreamSamples(requests(a[0], held), timeout=30, metadata=auth("alice"))
        self.assertTrue(next(first).HasField("ack"))
        with self.assertRaises(grpc.RpcError) as e:
            next(self.stub.StreamSamples(requests(a[1], queue.Queue()), timeout=10, metadata=auth("alice")))
        self.assertEqual(e.exception.code(), grpc.StatusCode.RESOURCE_EXHAUSTED)
        self.assertIn("--max-streams-per-principal", e.exception.details())
        bobs_hold = queue.Queue()
        bobs = self.stub.StreamSamples(requests(b, bobs_hold), timeout=30, metadata=auth("bob"))
        self.assertTrue(next(bobs).HasField("ack"))
        held.put(None)
        bobs_hold.put(None)
        list(first)
        list(bobs)
        # Closed streams no longer count.
        deadline = time.monotonic() + 5
        while True:
            again = self.stub.StreamSamples(requests(a[1], queue.Queue()), timeout=10, metadata=auth("alice"))
            try:
                self.assertTrue(next(again).HasField("ack"))
                again.cancel()
                break
            except grpc.RpcError:
                self.assertLess(time.monotonic(), deadline)
                time.sleep(0.05)

    def test_watches_per_principal(self):
        sid = self.create("bob")
        self.stream_batches("bob", sid, self.batches[:3])
        first = self.stub.WatchSession(pb.WatchSessionRequest(session_id=sid), timeout=30, metadata=auth("bob"))
        next(first)
        with self.assertRaises(grpc.RpcError) as e:
            next(self.stub.WatchSession(pb.WatchSessionRequest(session_id=sid), timeout=10, metadata=auth("bob")))
        self.assertEqual(e.exception.code(), grpc.StatusCode.RESOURCE_EXHAUSTED)
        self.assertIn("--max-watches-per-principal", e.exception.details())
        first.cancel()
        deadline = time.monotonic() + 5
        while True:  # the cancelled watch stops counting once the server has ended it
            try:
                again = self.stub.WatchSession(pb.WatchSessionRequest(session_id=sid), timeout=10, metadata=auth("bob"))
                next(again)
                again.cancel()
                break
            except grpc.RpcError:
                self.assertLess(time.monotonic(), deadline)
                time.sleep(0.05)

    def stream_batches(self, who, sid, batches):
        def requests():
            yield pb.StreamSamplesRequest(open=pb.StreamOpen(session_id=sid))
            for b in batches:
                yield pb.StreamSamplesRequest(batch=b)
        return list(self.stub.StreamSamples(requests(), timeout=30, metadata=auth(who)))

    def test_a_flooding_principal_is_held_to_its_rate_and_others_keep_their_latency(self):
        sid = self.create("flo")
        stop = time.monotonic() + 3.0
        accepted, refusals = [0], []

        def flood():
            seq_from = 0
            while time.monotonic() < stop:
                def requests():
                    yield pb.StreamSamplesRequest(open=pb.StreamOpen(session_id=sid))
                    for b in self.batches[seq_from:]:
                        yield pb.StreamSamplesRequest(batch=b)
                try:
                    for r in self.stub.StreamSamples(requests(), timeout=30, metadata=auth("flo")):
                        if r.HasField("ack"):
                            accepted[0] = max(accepted[0], r.ack.highest_sequence)
                except grpc.RpcError as e:
                    refusals.append(e)
                seq_from = accepted[0]

        import threading
        start = time.monotonic()
        flooder = threading.Thread(target=flood)
        flooder.start()
        # Meanwhile bob streams at his own pace, one batch in flight, and measures each acknowledgement.
        mine = self.create("bob")
        sent, latencies = {}, []
        import queue
        acks = queue.Queue()

        def one_at_a_time():
            yield pb.StreamSamplesRequest(open=pb.StreamOpen(session_id=mine))
            acks.get(timeout=10)  # the open's acknowledgement
            for b in self.batches[:40]:
                sent[b.sequence] = time.monotonic()
                yield pb.StreamSamplesRequest(batch=b)
                acks.get(timeout=10)
        for r in self.stub.StreamSamples(one_at_a_time(), timeout=60, metadata=auth("bob")):
            if r.HasField("ack"):
                if r.ack.highest_sequence in sent:
                    latencies.append(time.monotonic() - sent[r.ack.highest_sequence])
                acks.put(None)
        flooder.join()
        elapsed = time.monotonic() - start
        self.assertTrue(refusals, "the flood was never refused")
        # Over the rate; or, reconnecting before the server has closed the last stream, over the streams.
        odd = [e.details() for e in refusals if e.code() != grpc.StatusCode.RESOURCE_EXHAUSTED or not (
            "retry in" in e.details() or "--max-streams-per-principal" in e.details())]
        self.assertEqual(odd, [])
        self.assertTrue(any("retry in" in e.details() for e in refusals))
        samples = sum(len(b.ihdst.time_ns) + len(b.ins.time_ns) for b in self.batches[:accepted[0]])
        self.assertLessEqual(samples, self.RATE * (1 + elapsed))  # a second's burst, then the rate
        self.assertGreater(samples, self.RATE * 0.5)
        self.assertEqual(len(latencies), 40)
        latencies.sort()
        self.assertLess(latencies[int(0.95 * len(latencies))], 0.25, latencies)

    def test_the_client_waits_out_the_rate_limit_when_it_may_retry(self):
        ihdst, ins = flight("figure8")  # 37,476 samples: about two seconds at 20,000 a second
        token_file = os.path.join(SCRATCH, "flo.token")
        with open(token_file, "w") as f:
            f.write(TOKENS["flo"][1])
        start = time.monotonic()
        r = cli("submit", "--server", self.server.address, "--token-file", token_file, "--ihdst", ihdst, "--ins", ins,
                "--eop", EOP, "--batch-samples", "1000", "--retry-for", "30")
        self.assertGreater(time.monotonic() - start, 0.8)
        self.assertIn("retry in", r.stderr)
        offline = json.loads(cli("estimate", "--ihdst", ihdst, "--ins", ins, "--eop", EOP).stdout)
        self.assertEqual(without_ids(json.loads(r.stdout)), offline)


class Deadlines(unittest.TestCase):
    def test_a_server_that_never_answers_ends_in_the_clients_deadline(self):
        """A Python server whose ListSessions never returns: the CLI gives up at --call-deadline-s."""
        from concurrent import futures
        import threading
        release = threading.Event()

        class Stuck(pb_grpc.StarrefServiceServicer):
            def ListSessions(self, request, context):
                release.wait(30)
                return pb.ListSessionsResponse()

        server = grpc.server(futures.ThreadPoolExecutor(max_workers=4))
        pb_grpc.add_StarrefServiceServicer_to_server(Stuck(), server)
        port = server.add_insecure_port("127.0.0.1:0")
        server.start()
        try:
            start = time.monotonic()
            r = cli("sessions", "list", "--server", f"127.0.0.1:{port}", "--call-deadline-s", "1", check=False)
            took = time.monotonic() - start
        finally:
            release.set()
            server.stop(0)
        self.assertNotEqual(r.returncode, 0)
        self.assertIn("DEADLINE_EXCEEDED", r.stderr)
        self.assertLess(took, 5)
        self.assertGreater(took, 0.9)

    @classmethod
    def setUpClass(cls):
        cls.server = Server("--default-deadline-s", "1")
        ihdst, ins = flight("figure8")
        summary = json.loads(cli("submit", "--server", cls.server.address, "--ihdst", ihdst, "--ins", ins,
                                 "--eop", EOP).stdout)
        cls.session_id = summary["session_id"]
        cls.epochs = summary["epochs"]["paired"]
        # Without BDP probing the client's HTTP/2 window stays at 64 KiB, so a server whose pages
        # are not read stalls after that much instead of after megabytes.
        cls.channel = grpc.insecure_channel(cls.server.address, options=[("grpc.http2.bdp_probe", 0)])
        cls.stub = pb_grpc.StarrefServiceStub(cls.channel)

    @classmethod
    def tearDownClass(cls):
        cls.channel.close()
        cls.server.stop()

    def list_errors(self, page_size):
        return self.stub.ListAttitudeErrors(
            pb.ListAttitudeErrorsRequest(session_id=self.session_id, page_size=page_size), timeout=60)

    def test_the_servers_default_deadline_ends_a_slow_reader(self):
        """--default-deadline-s 1; the client asks for 60 s and reads a page (100 epochs) every 50 ms."""
        start, pages = time.monotonic(), 0
        with self.assertRaises(grpc.RpcError) as e:
            for _ in self.list_errors(100):
                pages += 1
                time.sleep(0.05)
        took = time.monotonic() - start
        self.assertEqual(e.exception.code(), grpc.StatusCode.DEADLINE_EXCEEDED, e.exception.details())
        self.assertIn("--default-deadline-s", e.exception.details())
        self.assertGreater(took, 0.9)
        self.assertLess(took, 5)
        self.assertLess(pages, self.epochs / 100 * 0.6)
        # A reader fast enough gets every epoch within the deadline.
        self.assertEqual(sum(len(p.errors.time_ns) for p in self.list_errors(1000)), self.epochs)

    def test_a_client_that_stops_reading_is_cancelled_after_the_deadline(self):
        """One epoch a page and no reads: the server's writes stall on flow control until its alarm cancels."""
        stalled = self.list_errors(1)
        first = next(stalled)  # the call is running; nothing more is read
        self.assertEqual(len(first.errors.time_ns), 1)
        deadline = time.monotonic() + 10
        while not any("client not reading" in line for line in self.server.log):
            self.assertLess(time.monotonic(), deadline, "".join(self.server.log))
            time.sleep(0.1)
        with self.assertRaises(grpc.RpcError) as e:
            list(stalled)
        self.assertEqual(e.exception.code(), grpc.StatusCode.CANCELLED)

    def test_a_long_conversion_ends_at_the_servers_default_deadline(self):
        """40,000 conversions, the most a request may carry (20 to 200 ms here, by the load), against
        --default-deadline-s 0.001: at least twenty times shorter than the fastest run."""
        server = Server("--default-deadline-s", "0.001")
        try:
            n = 40000
            req = pb.ConvertReferenceRequest(time_scale=pb.TIME_SCALE_TAI, frame_model=pb.FRAME_MODEL_IAU2006,
                                             time_ns=[1_700_000_000 * 10**9 + i * 40_000_000 for i in range(n)],
                                             lat_deg=[45.0] * n, lon_deg=[7.0] * n, alt_m=[1000.0] * n)
            with self.assertRaises(grpc.RpcError) as e:
                server.stub.ConvertReference(req, timeout=60)
            self.assertEqual(e.exception.code(), grpc.StatusCode.DEADLINE_EXCEEDED)
            self.assertRegex(e.exception.details(), r"--default-deadline-s\) at sample\[\d+\] of 40000")
        finally:
            server.stop()


if __name__ == "__main__":
    harness.main()
