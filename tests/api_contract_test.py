"""The API's promises as a third-party client meets them: Python stubs with default channel options
(a 4 MiB receive limit, like grpc-go's and grpc-java's), against the real server on loopback.

  api_contract_test.py BUILD_DIR SOURCE_DIR SCRATCH_DIR

- An ack of N means every batch 1…N of the stream is applied and durable: a gap is refused, on
  every store engine, across a crash and across a replica takeover (property test: random orders
  and duplications, the session's counts checked at every ack).
- Every response fits in 4 MiB for the largest request each RPC accepts.
- Every string and repeated field of a request has a bound, refused past it naming the field.
- Health by the service's name, while serving and while draining.
- CreateSession with a request_id: retried, concurrent or after a restart, one session.
- A watch ends: with the final estimate and OK on finalise, with NOT_FOUND on delete.

The flights are tests/data/flights/figure8 (see tests/data/README.md) and flights made by
`starref simulate`.
"""
import queue
import random
import signal
import threading
import time
import unittest

import harness
from harness import EOP, OneServer, Postgres, Server, cli, csv_rows, flight, ns, pb, read_batches, simulated
import grpc  # noqa: E402

MIB4 = 4 << 20
BATCHES = read_batches(*flight("figure8"), per_batch=25)[:40]  # 25 IHDST (1 s) and 100 INS samples each


def samples_of_first(n):
    return (sum(len(b.ihdst.time_ns) for b in BATCHES[:n]), sum(len(b.ins.time_ns) for b in BATCHES[:n]))


class Stream:
    """One StreamSamples call driven a message at a time: send a batch, read what it answers."""

    def __init__(self, stub, session_id, stream_id="", references=False):
        self.requests = queue.Queue()
        self.requests.put(pb.StreamSamplesRequest(
            open=pb.StreamOpen(session_id=session_id, stream_id=stream_id, send_references=references)))

        def feed():
            while (r := self.requests.get()) is not None:
                yield r
        self.call = stub.StreamSamples(feed(), timeout=120)
        self.responses = iter(self.call)
        self.open_ack = self.next_ack()

    def next_ack(self):
        """The next ack (estimates and references before it are skipped); raises grpc.RpcError."""
        for r in self.responses:
            if r.HasField("ack"):
                return r.ack.highest_sequence
        raise AssertionError("the stream ended with OK before an ack")

    def send(self, batch):
        self.requests.put(pb.StreamSamplesRequest(batch=batch))
        return self.next_ack()

    def close(self):
        self.requests.put(None)
        for _ in self.responses:
            pass


def counts(stub, sid):
    s = stub.GetSession(pb.GetSessionRequest(session_id=sid), timeout=10).session
    return (s.ihdst_samples, s.ins_samples)


class SequenceRule(unittest.TestCase):
    """Within a stream a batch is the next one or one already held; nothing else is acknowledged."""

    def engines(self):
        pg = Postgres()
        self.addCleanup(pg.stop)
        return {"memory": ("--store", "memory"), "sqlite": (), "postgres": ("--store", pg.uri)}

    def test_the_gap_of_the_report_is_refused_on_every_engine(self):
        for engine, args in self.engines().items():
            with self.subTest(engine):
                server = Server(*args)
                sid = server.stub.CreateSession(pb.CreateSessionRequest(), timeout=10).session.session_id
                s = Stream(server.stub, sid)
                self.assertEqual(s.open_ack, 0)
                acks = [s.send(BATCHES[q - 1]) for q in (1, 2, 2, 1)]
                self.assertEqual(acks, [1, 2, 2, 2])
                with self.assertRaises(grpc.RpcError) as ctx:
                    s.send(BATCHES[4])  # sequence 5: batch 3 was never sent
                self.assertEqual(ctx.exception.code(), grpc.StatusCode.FAILED_PRECONDITION)
                self.assertIn("batch.sequence = 5, expected 3", ctx.exception.details())
                self.assertEqual(counts(server.stub, sid), samples_of_first(2))
                # Reconnected, the stream resumes after 2: 4 is a gap too; 3 then 4 are taken.
                s = Stream(server.stub, sid)
                self.assertEqual(s.open_ack, 2)
                with self.assertRaises(grpc.RpcError) as ctx:
                    s.send(BATCHES[3])
                self.assertIn("expected 3", ctx.exception.details())
                s = Stream(server.stub, sid)
                self.assertEqual([s.send(BATCHES[2]), s.send(BATCHES[3])], [3, 4])
                s.close()
                self.assertEqual(counts(server.stub, sid), samples_of_first(4))
                server.stop()

    def run_random_client(self, rng, servers, sid, crash=None, steps=90):
        """A client that sends batches in a shuffled, duplicated order and reconnects after every
        refusal. At every ack N the session must hold exactly batches 1…N. `crash(step)` may stop
        the server and return the one to go on with."""
        held, server = 0, servers[0]
        s = Stream(server.stub, sid)
        self.assertEqual(s.open_ack, held)
        for step in range(steps):
            if crash and (nxt := crash(step, server)) is not None:
                server = nxt
                s = Stream(server.stub, sid)
                # Everything acknowledged survived; a batch sent and not yet acknowledged may have.
                self.assertIn(s.open_ack, (held, held + 1))
                held = s.open_ack
                self.assertEqual(counts(server.stub, sid), samples_of_first(held))
            # Mostly the next batch, often a repeat, sometimes one further on (a gap).
            pick = rng.random()
            if pick < 0.55:
                seq = min(held + 1, len(BATCHES))
            elif pick < 0.8:
                seq = rng.randint(1, max(1, held))
            else:
                seq = min(len(BATCHES), held + rng.randint(2, 5))
            try:
                ack = s.send(BATCHES[seq - 1])
            except grpc.RpcError as e:
                self.assertGreater(seq, held + 1, e.details())
                self.assertEqual(e.code(), grpc.StatusCode.FAILED_PRECONDITION)
                self.assertIn(f"batch.sequence = {seq}, expected {held + 1}", e.details())
                s = Stream(server.stub, sid)
                self.assertEqual(s.open_ack, held)
                continue
            self.assertLessEqual(seq, held + 1)
            held = max(held, seq)
            self.assertEqual(ack, held)
            self.assertEqual(counts(server.stub, sid), samples_of_first(ack))
        s.close()
        return held

    def test_random_orders_and_repeats_on_every_engine(self):
        for engine, args in self.engines().items():
            server = Server(*args)
            for seed in range(3):
                with self.subTest(engine=engine, seed=seed):
                    sid = server.stub.CreateSession(pb.CreateSessionRequest(), timeout=10).session.session_id
                    held = self.run_random_client(random.Random(seed), [server], sid)
                    self.assertGreater(held, 10)
            server.stop()

    def test_random_orders_across_a_crash(self):
        server = Server()
        sid = server.stub.CreateSession(pb.CreateSessionRequest(), timeout=10).session.session_id

        def crash(step, current):
            if step not in (25, 60):
                return None
            current.kill()
            return Server(data=current.data)
        self.run_random_client(random.Random(7), [server], sid, crash=crash)

    def test_random_orders_across_a_replica_takeover(self):
        pg = Postgres()
        self.addCleanup(pg.stop)
        a = Server("--store", pg.uri, "--replica-id", "a", "--lease-s", "1")
        b = Server("--store", pg.uri, "--replica-id", "b", "--lease-s", "1")
        sid = a.stub.CreateSession(pb.CreateSessionRequest(), timeout=10).session.session_id

        def takeover(step, current):
            if step != 40:
                return None
            current.kill()
            return b
        self.run_random_client(random.Random(11), [a], sid, crash=takeover)
        b.stop()


def big_ihdst_ins_batch(n):
    """One batch of `n` IHDST and `n` INS samples of a simulated flight at 100 Hz."""
    ihdst_path, ins_path = simulated(f"hz100-{n}", "--duration-s", str(n / 100 + 1), "--ihdst-rate-hz", "100",
                                     "--ins-rate-hz", "100")
    b = pb.SampleBatch(sequence=1)
    ih, ins = csv_rows(ihdst_path)[:n], csv_rows(ins_path)[:n]
    b.ihdst.time_ns.extend(ns(r["time"]) for r in ih)
    for col, key in (("q_is_w", "qw"), ("q_is_x", "qx"), ("q_is_y", "qy"), ("q_is_z", "qz")):
        getattr(b.ihdst, col).extend(float(r[key]) for r in ih)
    b.ins.time_ns.extend(ns(r["time"]) for r in ins)
    for col in ("lat_deg", "lon_deg", "alt_m", "roll_deg", "pitch_deg", "yaw_deg"):
        getattr(b.ins, col).extend(float(r[col]) for r in ins)
    return b


class ResponseSizes(OneServer):
    """The largest request each RPC accepts is answered within a default client's 4 MiB."""

    def test_convert_reference_at_its_limit_and_past_it(self):
        n = 40_000
        t0 = 1_300_000_000 * 10**9
        req = pb.ConvertReferenceRequest(
            time_ns=[t0 + 10_000_000 * i for i in range(n)], lat_deg=[45.0] * n, lon_deg=[179.99] * n,
            alt_m=[10_000.0] * n, q_is_w=[0.5] * n, q_is_x=[0.5] * n, q_is_y=[-0.5] * n, q_is_z=[0.5] * n)
        resp = self.stub.ConvertReference(req, timeout=120)
        self.assertEqual(len(resp.q_ns_w), n)
        self.assertLess(resp.ByteSize(), MIB4)
        req.time_ns.append(t0 + 10_000_000 * n)
        for col in ("lat_deg", "lon_deg", "alt_m", "q_is_w", "q_is_x", "q_is_y", "q_is_z"):
            getattr(req, col).append(getattr(req, col)[0])
        with self.assertRaises(grpc.RpcError) as ctx:
            self.stub.ConvertReference(req, timeout=60)
        self.assertEqual(ctx.exception.code(), grpc.StatusCode.RESOURCE_EXHAUSTED)
        self.assertIn("40001 samples; the limit is 40000", ctx.exception.details())

    def test_references_of_the_largest_batch_and_pages_of_its_errors(self):
        n = 100_000  # the server's --max-batch-samples
        batch = big_ihdst_ins_batch(n)
        sid = self.stub.CreateSession(pb.CreateSessionRequest(), timeout=10).session.session_id
        s = Stream(self.stub, sid, references=True)
        s.requests.put(pb.StreamSamplesRequest(batch=batch))
        s.requests.put(None)
        parts = [r.references for r in s.responses if r.HasField("references")]
        paired = self.stub.GetSession(pb.GetSessionRequest(session_id=sid), timeout=10).session.epochs.paired
        self.assertGreater(paired, 0.99 * n)
        self.assertEqual(sum(len(p.time_ns) for p in parts), paired)
        self.assertGreaterEqual(len(parts), 4)
        for p in parts:
            self.assertLessEqual(len(p.time_ns), 30_000)
            self.assertLess(p.ByteSize(), MIB4)
        times = [t for p in parts for t in p.time_ns]
        self.assertEqual(times, sorted(times))
        summary = self.stub.FinalizeSession(pb.FinalizeSessionRequest(session_id=sid), timeout=300).summary
        pages = list(self.stub.ListAttitudeErrors(
            pb.ListAttitudeErrorsRequest(session_id=sid, page_size=4_000_000_000), timeout=120))
        self.assertEqual(sum(len(p.errors.time_ns) for p in pages), summary.epochs.paired)
        self.assertTrue(all(len(p.errors.time_ns) <= 30_000 and p.ByteSize() < MIB4 for p in pages))

    def test_list_sessions_pages_by_bytes_too(self):
        rows = [pb.EopRow(mjd=41_317 + i, ut1_minus_utc_s=0.1, xp_arcsec=0.1, yp_arcsec=0.3) for i in range(40_000)]
        config = pb.SessionConfig(flight_id="f" * 256, readers=["r" * 128] * 64,
                                  earth_orientation=pb.EarthOrientationConfig(rows=rows))
        made = {self.stub.CreateSession(pb.CreateSessionRequest(config=config), timeout=60).session.session_id
                for _ in range(6)}
        listed, token, pages = set(), "", 0
        while True:
            resp = self.stub.ListSessions(pb.ListSessionsRequest(page_size=1000, page_token=token), timeout=60)
            self.assertLess(resp.ByteSize(), MIB4)
            listed |= {s.session_id for s in resp.sessions}
            pages += 1
            token = resp.next_page_token
            if not token:
                break
        self.assertTrue(made <= listed)
        self.assertGreaterEqual(pages, 3)  # 1.3 MB a session: two to a page at most


class StringBounds(OneServer):
    def refused(self, call, *needles):
        with self.assertRaises(grpc.RpcError) as ctx:
            call()
        self.assertEqual(ctx.exception.code(), grpc.StatusCode.INVALID_ARGUMENT, ctx.exception.details())
        for n in needles:
            self.assertIn(n, ctx.exception.details())
        self.assertLess(len(ctx.exception.details()), 300)  # the value is never echoed

    def create(self, **kw):
        request_id = kw.pop("request_id", "")
        return self.stub.CreateSession(pb.CreateSessionRequest(config=pb.SessionConfig(**kw), request_id=request_id),
                                       timeout=30)

    def test_every_string_and_list_has_a_bound(self):
        self.assertEqual(len(self.create(flight_id="é" * 128).session.config.flight_id.encode()), 256)
        self.refused(lambda: self.create(flight_id="x" * 257), "config.flight_id is 257 bytes; the limit is 256")
        self.refused(lambda: self.create(flight_id="x" * (32 << 20)), "config.flight_id", "the limit is 256")
        self.create(readers=["r" * 128] * 64)
        self.refused(lambda: self.create(readers=["r"] * 65), "config.readers has 65 names; the limit is 64")
        self.refused(lambda: self.create(readers=["ok", "r" * 129]), "config.readers[1] is 129 bytes")
        self.refused(lambda: self.create(request_id="q" * 129), "request_id is 129 bytes; the limit is 128")
        rows = [pb.EopRow(mjd=40_000 + i) for i in range(40_001)]
        self.refused(lambda: self.create(earth_orientation=pb.EarthOrientationConfig(rows=rows)),
                     "config.earth_orientation.rows has 40001 rows; the limit is 40000")
        self.refused(lambda: self.stub.ConvertReference(pb.ConvertReferenceRequest(
            earth_orientation=pb.EarthOrientationConfig(rows=rows)), timeout=30), "earth_orientation.rows has 40001")
        long_id = "s" * 129
        self.refused(lambda: self.stub.GetSession(pb.GetSessionRequest(session_id=long_id), timeout=10),
                     "session_id is 129 bytes")
        self.refused(lambda: self.stub.ListSessions(pb.ListSessionsRequest(page_token=long_id), timeout=10),
                     "page_token is 129 bytes")
        self.refused(lambda: list(self.stub.WatchSession(pb.WatchSessionRequest(session_id=long_id), timeout=10)),
                     "session_id is 129 bytes")
        sid = self.create().session.session_id
        self.refused(lambda: Stream(self.stub, sid, stream_id="t" * 129), "open.stream_id is 129 bytes")
        # Nothing refused was kept, and every default client can still list.
        self.assertTrue(all(len(s.config.flight_id) <= 256 for s in
                            self.stub.ListSessions(pb.ListSessionsRequest(), timeout=10).sessions))


def health_check(channel, service):
    """grpc.health.v1.Health/Check by hand (field 1, the service name): the status number."""
    name = service.encode()
    check = channel.unary_unary("/grpc.health.v1.Health/Check", request_serializer=lambda x: x,
                                response_deserializer=lambda x: x)
    resp = check(b"\x0a" + bytes([len(name)]) + name if name else b"", timeout=5)
    return resp[1] if resp else 0  # an absent status is UNKNOWN (0)


class HealthAndIdempotency(unittest.TestCase):
    SERVICE = "starref.v1.StarrefService"

    def test_health_by_the_service_name_while_serving_and_while_draining(self):
        server = Server()
        self.assertEqual(health_check(server.channel, ""), 1)  # SERVING
        self.assertEqual(health_check(server.channel, self.SERVICE), 1)
        with self.assertRaises(grpc.RpcError) as ctx:
            health_check(server.channel, "no.such.Service")
        self.assertEqual(ctx.exception.code(), grpc.StatusCode.NOT_FOUND)
        # A watcher of the service's health sees NOT_SERVING (2) as the drain begins.
        name = self.SERVICE.encode()
        watch = server.channel.unary_stream("/grpc.health.v1.Health/Watch", request_serializer=lambda x: x,
                                            response_deserializer=lambda x: x)(b"\x0a" + bytes([len(name)]) + name,
                                                                               timeout=30)
        seen = []
        reader = threading.Thread(target=lambda: [seen.append(r[1] if r else 0) for r in _until_error(watch)])
        reader.start()
        sid = server.stub.CreateSession(pb.CreateSessionRequest(), timeout=10).session.session_id
        s = Stream(server.stub, sid)
        s.send(BATCHES[0])
        deadline = time.monotonic() + 5
        while not seen and time.monotonic() < deadline:
            time.sleep(0.01)
        server.proc.send_signal(signal.SIGTERM)
        reader.join(timeout=20)
        self.assertEqual(seen[0], 1)
        self.assertIn(2, seen, seen)
        server.proc.wait(timeout=30)

    def test_create_with_one_request_id_makes_one_session(self):
        server = Server()
        config = pb.SessionConfig(flight_id="retried")
        req = pb.CreateSessionRequest(config=config, request_id="3f0b7c1e-5d2a-4c8e-9b61-0a7d2e4f9c13")
        first = server.stub.CreateSession(req, timeout=10).session.session_id
        self.assertEqual(server.stub.CreateSession(req, timeout=10).session.session_id, first)
        # Concurrent retries (a client whose deadline passed while the first was being committed).
        req2 = pb.CreateSessionRequest(config=config, request_id="concurrent")
        ids, threads = [], [threading.Thread(target=lambda: ids.append(
            server.stub.CreateSession(req2, timeout=10).session.session_id)) for _ in range(8)]
        for t in threads:
            t.start()
        for t in threads:
            t.join()
        self.assertEqual(len(set(ids)), 1)
        # The same id for another configuration is a mistake, named.
        with self.assertRaises(grpc.RpcError) as ctx:
            server.stub.CreateSession(pb.CreateSessionRequest(config=pb.SessionConfig(flight_id="other"),
                                                              request_id=req.request_id), timeout=10)
        self.assertEqual(ctx.exception.code(), grpc.StatusCode.ALREADY_EXISTS)
        self.assertIn(first, ctx.exception.details())
        # Without a request id every create is a new session.
        plain = {server.stub.CreateSession(pb.CreateSessionRequest(config=config), timeout=10).session.session_id
                 for _ in range(2)}
        self.assertEqual(len(plain), 2)
        # After a crash the request id still names its session.
        server.kill()
        server = Server(data=server.data)
        self.assertEqual(server.stub.CreateSession(req, timeout=10).session.session_id, first)
        listed = server.stub.ListSessions(pb.ListSessionsRequest(), timeout=10).sessions
        self.assertEqual(sorted(s.session_id for s in listed), sorted({first, ids[0]} | plain))
        server.stop()

    def test_the_command_line_client_sends_a_request_id(self):
        # The CLI's client (StarrefClient) sends a request id of its own, kept across its retries:
        # its session's id is the one derived from it.
        server = Server()
        ihdst, ins = flight("figure8")
        r = cli("submit", "--server", server.address, "--ihdst", ihdst, "--ins", ins, "--eop", EOP)
        self.assertIn('"session_id"', r.stdout)
        listed = server.stub.ListSessions(pb.ListSessionsRequest(), timeout=10).sessions
        self.assertEqual(len(listed), 1)
        self.assertTrue(listed[0].session_id.startswith("r"), listed[0].session_id)
        server.stop()


def _until_error(it):
    try:
        yield from it
    except grpc.RpcError:
        return


class WatchEnds(OneServer):
    def session_with_batches(self, n):
        sid = self.stub.CreateSession(pb.CreateSessionRequest(), timeout=10).session.session_id
        s = Stream(self.stub, sid)
        for b in BATCHES[:n]:
            s.send(b)
        s.close()
        return sid

    def test_a_watch_ends_with_the_final_estimate_on_finalise(self):
        sid = self.session_with_batches(20)
        watch = self.stub.WatchSession(pb.WatchSessionRequest(session_id=sid), timeout=60)
        first = next(watch)
        self.assertFalse(first.final)
        summary = self.stub.FinalizeSession(pb.FinalizeSessionRequest(session_id=sid), timeout=60).summary
        rest = list(watch)  # ends by itself, with OK
        self.assertEqual(watch.code(), grpc.StatusCode.OK)
        self.assertTrue(rest and rest[-1].final)
        last = rest[-1]
        self.assertEqual(last.epochs.paired, summary.epochs.paired)
        self.assertEqual(last.installation_error_deg, summary.installation_error_deg)
        self.assertEqual(last.misalignment_error_sigma_deg, summary.misalignment_error_sigma_deg)
        self.assertEqual(last.ame_after_deg.yaw.p95_abs, summary.ame_after_deg.yaw.p95_abs)
        # A watch of a finalised session: the final estimate at once, then OK.
        late = list(self.stub.WatchSession(pb.WatchSessionRequest(session_id=sid), timeout=10))
        self.assertEqual(len(late), 1)
        self.assertTrue(late[0].final)

    def test_a_watch_ends_with_not_found_on_delete(self):
        sid = self.session_with_batches(5)
        watch = self.stub.WatchSession(pb.WatchSessionRequest(session_id=sid), timeout=60)
        next(watch)
        self.stub.DeleteSession(pb.DeleteSessionRequest(session_id=sid), timeout=10)
        with self.assertRaises(grpc.RpcError) as ctx:
            list(watch)
        self.assertEqual(ctx.exception.code(), grpc.StatusCode.NOT_FOUND)
        self.assertIn("deleted", ctx.exception.details())


if __name__ == "__main__":
    harness.main()
