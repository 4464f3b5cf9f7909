#!/usr/bin/python3
"""Scale-out: two starref-server replicas sharing a private PostgreSQL, behind nginx.

  scaleout_test.py BUILD_DIR SOURCE_DIR SCRATCH_DIR

Every process is started here, on 127.0.0.1: PostgreSQL from Debian's binaries in a fresh
directory, two servers with --store postgres://…, and nginx (grpc_pass) in front of them.
"""
import json
import os
import signal
import subprocess
import tempfile
import threading
import time
import unittest

import harness
from harness import EOP, SCRATCH, STARREF, Postgres, Server, cli, flight, free_port, pb, pb_grpc, read_batches, without_ids
import grpc  # noqa: E402

LEASE_S = 2

NGINX_CONF = """
daemon off;
worker_processes 1;
pid {dir}/nginx.pid;
error_log {dir}/error.log info;
events {{ worker_connections 1024; }}
http {{
  access_log off;
  client_body_temp_path {dir}/body;
  proxy_temp_path {dir}/proxy;
  fastcgi_temp_path {dir}/fastcgi;
  uwsgi_temp_path {dir}/uwsgi;
  scgi_temp_path {dir}/scgi;
  upstream starref {{
    server 127.0.0.1:{a} max_fails=1 fail_timeout=2s;
    server 127.0.0.1:{b} max_fails=1 fail_timeout=2s;
  }}
  server {{
    listen 127.0.0.1:{port} http2;
    http2_max_concurrent_streams 1000;
    client_max_body_size 0;
    client_body_timeout 1h;
    location / {{
      grpc_pass grpc://starref;
      grpc_read_timeout 1h;
      grpc_send_timeout 1h;
      grpc_socket_keepalive on;
      grpc_next_upstream error timeout http_502 http_503;
      grpc_next_upstream_tries 2;
    }}
  }}
}}
"""


def text(path):
    with open(path) as f:
        return f.read()


class Nginx:
    def __init__(self, upstreams):
        self.dir = tempfile.mkdtemp(prefix="nginx-", dir=SCRATCH)
        os.chmod(self.dir, 0o777)  # the workers run as nobody when started by root
        conf = os.path.join(self.dir, "nginx.conf")
        # nginx cannot be told to choose its port: a free one is picked, and picked again should
        # another process take it before nginx binds it.
        for attempt in range(5):
            self.port = free_port()
            with open(conf, "w") as f:
                f.write(NGINX_CONF.format(dir=self.dir, a=upstreams[0], b=upstreams[1], port=self.port))
            self.proc = subprocess.Popen(["/usr/sbin/nginx", "-c", conf, "-p", self.dir], stderr=subprocess.DEVNULL)
            self.address = f"127.0.0.1:{self.port}"
            deadline = time.monotonic() + 10
            while not os.path.exists(os.path.join(self.dir, "nginx.pid")):
                if self.proc.poll() is not None or time.monotonic() > deadline:
                    break
                time.sleep(0.02)
            else:
                return
            log = text(os.path.join(self.dir, "error.log"))
            if self.proc.poll() is None or "Address already in use" not in log or attempt == 4:
                raise RuntimeError("nginx did not start: " + log)

    def stop(self):
        self.proc.terminate()
        self.proc.wait(timeout=10)


class ScaleOut(unittest.TestCase):
    def setUp(self):
        self.pg = Postgres()
        self.replicas = {name: self.replica(name) for name in ("a", "b")}
        self.nginx = Nginx([r.port for r in self.replicas.values()])

    def tearDown(self):
        self.nginx.stop()
        for r in self.replicas.values():
            if r.proc.poll() is None:
                r.proc.send_signal(signal.SIGCONT)
                r.kill()
        self.pg.stop()

    def replica(self, name, lease_s=LEASE_S):
        return Server("--store", self.pg.uri, "--replica-id", name, "--lease-s", str(lease_s))

    def holder(self):
        rows = self.pg.query("SELECT holder, epoch FROM starref_leases")
        return rows[0] if rows else None

    def stored_batches(self):
        return int(self.pg.query("SELECT count(*) FROM starref_batches")[0][0])

    def assert_stored_exactly_once(self, batches):
        total, distinct, highest = self.pg.query(
            "SELECT count(*), count(DISTINCT (stream_id, sequence)), max(sequence) FROM starref_batches")[0]
        self.assertEqual((int(total), int(distinct), int(highest)), (batches, batches, batches))

    def test_a_live_stream_rides_through_the_loss_of_its_replica(self):
        ihdst, ins = flight("figure8")
        offline = json.loads(cli("estimate", "--ihdst", ihdst, "--ins", ins, "--eop", EOP).stdout)
        out = open(os.path.join(SCRATCH, "scaleout-stream.out"), "w")
        err_path = os.path.join(SCRATCH, "scaleout-stream.err")
        err = open(err_path, "w")
        # 300 s of flight at 30x: 10 s, in batches of 250 samples (150 batches).
        client = subprocess.Popen([STARREF, "stream", "--server", self.nginx.address, "--ihdst", ihdst, "--ins", ins,
                                   "--eop", EOP, "--rate", "30", "--retry-for", "30"], stdout=out, stderr=err)
        deadline = time.monotonic() + 30
        while self.holder() is None or self.stored_batches() < 20:
            self.assertLess(time.monotonic(), deadline, "the stream never got going")
            self.assertIsNone(client.poll(), text(err_path))
            time.sleep(0.05)
        # The writer of the session is the one that holds its lease (it may already have moved once).
        holder, epoch = self.holder()
        before = self.stored_batches()
        killed_at = time.monotonic()
        self.replicas[holder].kill()
        survivor = "b" if holder == "a" else "a"
        # The survivor takes the lease and the stream goes on there.
        while True:
            now = self.holder()
            if now[0] == survivor and self.stored_batches() > before:
                break
            self.assertLess(time.monotonic() - killed_at, 20, f"no takeover: {now}, {text(err_path)}")
            time.sleep(0.02)
        takeover = time.monotonic() - killed_at
        self.assertEqual(client.wait(timeout=120), 0, text(err_path))
        out.close()
        err.close()
        lines = [json.loads(line) for line in text(out.name).splitlines() if line.strip()]
        summary = lines[-1]
        self.assertEqual(without_ids(summary), offline)
        self.assertGreater(int(self.holder()[1]), int(epoch))
        self.assertTrue(any("took over session" in line for line in self.replicas[survivor].log))
        sid = summary["session_id"]
        n = int(self.pg.query(f"SELECT max(sequence) FROM starref_batches WHERE session_id = '{sid}'")[0][0])
        self.assert_stored_exactly_once(n)
        self.assertIn("retry", text(err_path))
        print(f"\ntakeover after kill -9 of replica {holder}: {takeover:.2f} s (lease {LEASE_S} s)")

    def test_submits_through_nginx_never_wait_for_a_lease(self):
        """Leases of 30 s: a session created on one replica and streamed or finalised on the other
        is taken over at once (a lease is held only while a stream is open), not after 30 s."""
        self.nginx.stop()
        for r in self.replicas.values():
            r.stop()
        self.replicas = {name: self.replica(name, lease_s=30) for name in ("a", "b")}
        self.nginx = Nginx([r.port for r in self.replicas.values()])
        ihdst, ins = flight("figure8")
        offline = json.loads(cli("estimate", "--ihdst", ihdst, "--ins", ins, "--eop", EOP).stdout)
        ids = []
        for _ in range(4):  # round robin: create, stream and finalise land on either replica
            start = time.monotonic()
            r = cli("submit", "--server", self.nginx.address, "--ihdst", ihdst, "--ins", ins, "--eop", EOP)
            self.assertLess(time.monotonic() - start, 15)
            self.assertEqual(without_ids(json.loads(r.stdout)), offline)
            ids.append(json.loads(r.stdout)["session_id"])
        # Every replica shows every session finalised, also the one that streamed it last and
        # kept its own copy (it must see that another took the lease since).
        for replica in self.replicas.values():
            listed = replica.stub.ListSessions(pb.ListSessionsRequest(), timeout=10).sessions
            self.assertEqual(sorted(s.session_id for s in listed), sorted(ids))
            self.assertEqual({s.state for s in listed}, {pb.SESSION_STATE_FINALIZED})
            for sid in ids:
                summary = replica.stub.GetSummary(pb.GetSummaryRequest(session_id=sid), timeout=10).summary
                self.assertEqual(summary.epochs.paired, offline["epochs"]["paired"])
        moved = sum("took over session" in line for r in self.replicas.values() for line in r.log)
        self.assertGreater(moved, 0)  # some work did cross replicas
        self.assertEqual(self.pg.query("SELECT count(*) FROM starref_sessions WHERE summary IS NOT NULL")[0][0], "4")

    def test_a_replica_whose_lease_was_taken_while_it_was_paused_cannot_write(self):
        ihdst, ins = flight("figure8")
        batches = read_batches(ihdst, ins, per_batch=100)  # 75 batches
        a, b = self.replicas["a"], self.replicas["b"]
        sid = a.stub.CreateSession(pb.CreateSessionRequest(config=pb.SessionConfig(flight_id="paused")),
                                   timeout=10).session.session_id
        # Replica a takes the first 20 batches on a stream that stays open.
        import queue
        to_a = queue.Queue()

        def requests_a():
            yield pb.StreamSamplesRequest(open=pb.StreamOpen(session_id=sid))
            while (item := to_a.get()) is not None:
                yield pb.StreamSamplesRequest(batch=item)
        replies_a = a.stub.StreamSamples(requests_a(), timeout=60)
        acks_a = queue.Queue()

        def read_a():
            try:
                for r in replies_a:
                    if r.HasField("ack"):
                        acks_a.put(r.ack.highest_sequence)
            except grpc.RpcError as e:
                acks_a.put(e)
        threading.Thread(target=read_a, daemon=True).start()
        self.assertEqual(acks_a.get(timeout=10), 0)
        for batch in batches[:20]:
            to_a.put(batch)
        while (got := acks_a.get(timeout=10)) != 20:
            self.assertIsInstance(got, int)
        self.assertEqual(self.holder()[0], "a")

        a.proc.send_signal(signal.SIGSTOP)
        try:
            # Its lease ends; replica b takes the session over and writes batches 21-40.
            start = time.monotonic()

            def requests_b():
                yield pb.StreamSamplesRequest(open=pb.StreamOpen(session_id=sid))
                for batch in batches[20:40]:
                    yield pb.StreamSamplesRequest(batch=batch)
            replies_b = list(b.stub.StreamSamples(requests_b(), timeout=60))
            acks_b = [r.ack.highest_sequence for r in replies_b if r.HasField("ack")]
            self.assertEqual((acks_b[0], acks_b[-1]), (20, 40))
            self.assertGreater(time.monotonic() - start, LEASE_S * 0.5)  # it had to wait out a's lease
            self.assertEqual(self.holder()[0], "b")
        finally:
            a.proc.send_signal(signal.SIGCONT)
        # Replica a still thinks it writes the session: batch 21, the next on its old stream as far
        # as a knows, is refused by the store (a's epoch is old; b has stored 21 since), and the
        # stream ends so that its client reconnects.
        to_a.put(batches[20])
        end = acks_a.get(timeout=20)
        self.assertIsInstance(end, grpc.RpcError)
        self.assertEqual(end.code(), grpc.StatusCode.UNAVAILABLE)
        # Refused by the store, or (if a's snapshot write was refused first) by a itself, which
        # then knows it lost the lease.
        self.assertRegex(end.details(), "no longer holds its lease|written by another server now")
        to_a.put(None)
        self.assert_stored_exactly_once(40)
        self.assertEqual(self.holder()[0], "b")

    def test_watchers_on_another_replica_see_the_estimates(self):
        a, b = self.replicas["a"], self.replicas["b"]
        # Watched on b, written on a; then watched on the replica that created the session (its
        # own copy, until the stream opens on the other and it follows the store).
        for watched_on, written_on in ((b, a), (a, b)):
            with self.subTest(watched_on=watched_on.address):
                self.watch_while_streaming(watched_on, written_on)

    def watch_while_streaming(self, watched_on, written_on):
        ihdst, ins = flight("figure8")
        batches = read_batches(ihdst, ins, per_batch=100)  # 75 batches
        a, b = written_on, watched_on
        sid = self.replicas["a"].stub.CreateSession(
            pb.CreateSessionRequest(config=pb.SessionConfig(flight_id="watched")), timeout=10).session.session_id
        watch = b.stub.WatchSession(pb.WatchSessionRequest(session_id=sid), timeout=60)
        seen, ended = [], []

        def read():
            try:
                for e in watch:
                    seen.append((time.monotonic(), e.highest_sequence, e.final))
                ended.append(grpc.StatusCode.OK)
            except grpc.RpcError as e:
                ended.append(e.code())
        reader = threading.Thread(target=read, daemon=True)
        reader.start()

        def requests():
            yield pb.StreamSamplesRequest(open=pb.StreamOpen(session_id=sid))
            for batch in batches[:60]:
                time.sleep(0.05)  # 3 s in all
                yield pb.StreamSamplesRequest(batch=batch)
        list(a.stub.StreamSamples(requests(), timeout=60))
        done = time.monotonic()
        while not seen or seen[-1][1] < 60:
            self.assertLess(time.monotonic() - done, 5, seen)
            time.sleep(0.05)
        self.assertGreaterEqual(len(seen), 2)  # updates while the stream ran, not only at the end
        self.assertLess(seen[0][0], done)
        # The same summary from either replica; the watch ends there by itself, with the final
        # estimate and OK.
        summary = a.stub.FinalizeSession(pb.FinalizeSessionRequest(session_id=sid), timeout=60).summary
        self.assertEqual(b.stub.GetSummary(pb.GetSummaryRequest(session_id=sid), timeout=10).summary, summary)
        reader.join(timeout=10)
        self.assertEqual(ended, [grpc.StatusCode.OK], seen[-3:])
        self.assertTrue(seen[-1][2], seen[-3:])


if __name__ == "__main__":
    harness.main()
