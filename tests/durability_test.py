#!/usr/bin/python3
"""Durability of starref-server's sessions (design §8): what was acknowledged survives kill -9,
restarts and a full disk, and is applied exactly once.

  durability_test.py BUILD_DIR SOURCE_DIR SCRATCH_DIR

STARREF_CRASH_KILLS=N (default 20) sets how many times the crash test kills the server; a local
long run: STARREF_CRASH_KILLS=200 ctest -R durability --timeout 3600.
"""
import http.client
import json
import math
import os
import random
import sqlite3
import subprocess
import threading
import time
import unittest

import harness
from harness import EOP, SCRATCH, SERVER, STARREF, Server, cli, flight, pb, read_batches, without_ids
from loopback_proxy import HTTP2_HEADERS, LoopbackProxy, http2_frames
import grpc  # noqa: E402

FIGURE8_IHDST_ROWS, FIGURE8_INS_ROWS = 7475, 30001  # data rows of tests/data/flights/figure8


def assert_same_summary(test, got, want, tol_deg=1e-9, path="summary"):
    """Same keys, same integers and strings, floats equal to tol_deg (all angles here are degrees)."""
    test.assertEqual(type(got), type(want), path)
    if isinstance(want, dict):
        test.assertEqual(sorted(got), sorted(want), path)
        for k in want:
            assert_same_summary(test, got[k], want[k], tol_deg, f"{path}.{k}")
    elif isinstance(want, list):
        test.assertEqual(len(got), len(want), path)
        for i, (g, w) in enumerate(zip(got, want)):
            assert_same_summary(test, g, w, tol_deg, f"{path}[{i}]")
    elif isinstance(want, float):
        test.assertLessEqual(abs(got - want), tol_deg, path)
    else:
        test.assertEqual(got, want, path)


def stored_batches(data_dir, session_id):
    """(stream, sequence, ihdst samples, ins samples) of every stored batch, read with sqlite3."""
    db = sqlite3.connect(f"file:{os.path.join(data_dir, 'starref.db')}?mode=ro", uri=True)
    try:
        rows = db.execute("SELECT stream_id, sequence, payload FROM batches WHERE session_id = ? "
                          "ORDER BY stream_id, sequence", (session_id,)).fetchall()
    finally:
        db.close()
    out = []
    for stream_id, seq, payload in rows:
        b = pb.SampleBatch.FromString(payload)
        out.append((stream_id, seq, len(b.ihdst.time_ns), len(b.ins.time_ns)))
    return out


def readyz(server):
    conn = http.client.HTTPConnection("127.0.0.1", server.http_port, timeout=10)
    conn.request("GET", "/readyz")
    status = conn.getresponse().status
    conn.close()
    return status


def create(stub, flight_id):
    return stub.CreateSession(pb.CreateSessionRequest(config=pb.SessionConfig(flight_id=flight_id)),
                              timeout=10).session.session_id


def stream_until_error(stub, session_id, batches):
    """Streams; returns (highest acknowledged sequence, the error or None)."""
    def requests():
        yield pb.StreamSamplesRequest(open=pb.StreamOpen(session_id=session_id))
        for b in batches:
            yield pb.StreamSamplesRequest(batch=b)
    acked = 0
    try:
        for r in stub.StreamSamples(requests(), timeout=120):
            if r.HasField("ack"):
                acked = max(acked, r.ack.highest_sequence)
    except grpc.RpcError as e:
        return acked, e
    return acked, None


def open_ack(stub, session_id):
    """The server's acknowledgement on open: the highest stored sequence."""
    def requests():
        yield pb.StreamSamplesRequest(open=pb.StreamOpen(session_id=session_id))
    return next(iter(stub.StreamSamples(requests(), timeout=10))).ack.highest_sequence


def latest_estimate(stub, session_id):
    watch = stub.WatchSession(pb.WatchSessionRequest(session_id=session_id), timeout=10)
    first = next(watch)
    watch.cancel()
    return first


def counts(stub, session_id):
    s = stub.GetSession(pb.GetSessionRequest(session_id=session_id), timeout=10).session
    return (s.state, s.epochs.paired, s.epochs.unpaired, s.ihdst_samples, s.ins_samples)


def offline(ihdst, ins):
    """The offline summary; yaw-only's verdict is NOT_OBSERVABLE (exit 3), the others' OK."""
    r = cli("estimate", "--ihdst", ihdst, "--ins", ins, "--eop", EOP, check=False)
    s = json.loads(r.stdout)
    assert r.returncode == (0 if s["verdict"] == "VERDICT_OK" else 3), r.stderr
    return s


def assert_finalizes_as_offline(test, stub, sid, ihdst, ins):
    """FinalizeSession gives the offline estimate's epochs, X and Y (1e-9 deg); returns the summary."""
    summary = stub.FinalizeSession(pb.FinalizeSessionRequest(session_id=sid), timeout=60).summary
    want = offline(ihdst, ins)
    test.assertEqual(summary.epochs.paired, want["epochs"]["paired"], sid)
    for key in ("installation_error_deg", "misalignment_error_deg"):
        for a in ("roll", "pitch", "yaw"):
            test.assertLessEqual(abs(getattr(getattr(summary, key), a) - want[key][a]), 1e-9, f"{sid} {key}.{a}")
    return summary


def wait_for_a_line(out_file, proc, timeout_s):
    """Until `proc` has written a whole line to `out_file` (opened w+); fails if it exits first."""
    deadline = time.monotonic() + timeout_s
    while True:
        with open(out_file.name) as f:
            if "\n" in f.read():
                return
        if proc.poll() is not None:
            raise AssertionError(f"{' '.join(proc.args)} exited {proc.returncode} before printing a line")
        if time.monotonic() > deadline:
            raise AssertionError(f"no line from {' '.join(proc.args)} in {timeout_s} s")
        time.sleep(0.05)


class CreateWindowTest(unittest.TestCase):
    def test_a_server_killed_between_the_create_commit_and_its_reply_leaves_the_retry_one_session(self):
        """The server dies once CreateSession is committed and its reply is on the way (the first
        response HEADERS frame the proxy sees); the client's retry, with the same request_id, must
        find that session on the restarted server and not make a second."""
        ihdst, ins = flight("figure8")
        server = Server()
        port, data = server.port, server.data
        killed = threading.Event()
        received = {}

        def kill_at_the_first_reply(connection, chunk):
            if killed.is_set():
                return True
            buffer = received.setdefault(connection, bytearray())
            buffer += chunk
            if any(kind == HTTP2_HEADERS and stream > 0 for kind, _, stream in http2_frames(buffer)):
                server.kill()
                killed.set()
                return False  # the reply never reaches the client
            return True

        proxy = LoopbackProxy(("127.0.0.1", port), server_bytes=kill_at_the_first_reply)
        client = subprocess.Popen([STARREF, "submit", "--server", proxy.address, "--ihdst", ihdst, "--ins", ins,
                                   "--eop", EOP, "--flight-id", "window", "--retry-for", "60"],
                                  stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)
        try:
            self.assertTrue(killed.wait(timeout=120), "the proxy never saw CreateSession's reply")
            server = Server(data=data, port=port)
            out, err = client.communicate(timeout=300)
        finally:
            if client.poll() is None:
                client.kill()
            proxy.close()
        try:
            self.assertEqual(client.returncode, 0, err)
            self.assertIn("CreateSession", err)
            self.assertIn("retrying", err)
            self.assertIn("recovered 1 sessions (1 active", "".join(server.log))
            summary = json.loads(out.strip().splitlines()[-1])
            sessions = server.stub.ListSessions(pb.ListSessionsRequest(), timeout=10).sessions
            self.assertEqual([s.session_id for s in sessions], [summary["session_id"]])
            self.assertEqual(sessions[0].config.flight_id, "window")
            assert_same_summary(self, without_ids(summary), offline(ihdst, ins))
        finally:
            server.stop()


class CrashTest(unittest.TestCase):
    def test_kill_9_at_random_moments_loses_and_repeats_nothing(self):
        kills_wanted = int(os.environ.get("STARREF_CRASH_KILLS", "20"))
        seed = int(os.environ.get("STARREF_CRASH_SEED", str(int(time.time()))))
        rng = random.Random(seed)
        print(f"crash test: {kills_wanted} kills, seed {seed} (STARREF_CRASH_SEED to repeat)")
        ihdst, ins = flight("figure8")
        data = os.path.join(SCRATCH, f"crash-{seed}")
        server = Server(data=data)
        port = server.port  # the kernel's choice, kept for every restart
        # The flight lasts about 300 s; replayed so that it outlasts the kills (0.2-1.0 s apart, plus
        # the restart, slower under the sanitizers).
        rate = max(1.0, 300.0 / (kills_wanted * 1.5))
        # Files, not pipes: a pipe nobody reads until the end would stall the client.
        out_file = open(os.path.join(SCRATCH, f"crash-{seed}.out"), "w+")
        err_file = open(os.path.join(SCRATCH, f"crash-{seed}.err"), "w+")
        client = subprocess.Popen([STARREF, "stream", "--server", f"127.0.0.1:{port}", "--ihdst", ihdst, "--ins", ins,
                                   "--eop", EOP, "--flight-id", "crash", "--rate", str(rate), "--batch-samples", "25",
                                   "--retry-for", "30"], stdout=out_file, stderr=err_file, text=True)
        kills, recovered_lines = 0, []
        try:
            # The kills start once the client holds its session: the client prints its first running
            # estimate only after CreateSession answered and a batch was acknowledged. A kill before
            # that answer is the window CreateWindowTest covers, deterministically.
            wait_for_a_line(out_file, client, timeout_s=120)
            while kills < kills_wanted and client.poll() is None:
                time.sleep(rng.uniform(0.2, 1.0))  # the random moment of the next kill, not a wait
                server.kill()
                kills += 1
                server = Server(data=data, port=port)
                recovered_lines.append(next(l for l in server.log if "recovered" in l))
            client.wait(timeout=600)
        finally:
            if client.poll() is None:
                client.kill()
        with out_file, err_file:
            out_file.seek(0)
            err_file.seek(0)
            out, err = out_file.read(), err_file.read()
        self.assertEqual(client.returncode, 0, err)
        self.assertGreaterEqual(kills, kills_wanted, "the flight ended before the kills did: lower --rate")
        # Each kill breaks the stream, unless it lands while the client is still reconnecting to the
        # last server (then one retry covers two kills).
        self.assertGreaterEqual(err.count("retrying"), kills // 2, err)
        lines = out.strip().splitlines()
        summary = json.loads(lines[-1])
        self.assertGreater(len(lines), 20)
        assert_same_summary(self, without_ids(summary), offline(ihdst, ins))
        self.assertTrue(all("recovered 1 sessions" in l for l in recovered_lines), recovered_lines)

        sid = summary["session_id"]
        state = counts(server.stub, sid)
        self.assertEqual(state[0], pb.SESSION_STATE_FINALIZED)
        self.assertEqual(state[3:], (FIGURE8_IHDST_ROWS, FIGURE8_INS_ROWS))
        self.assertEqual(server.stop(), 0)
        stored = stored_batches(data, sid)
        # Every batch once: sequences 1..N without a gap, and their samples are the files' rows.
        self.assertEqual([s[1] for s in stored], list(range(1, len(stored) + 1)))
        self.assertEqual({s[0] for s in stored}, {""})
        self.assertEqual(sum(s[2] for s in stored), FIGURE8_IHDST_ROWS)
        self.assertEqual(sum(s[3] for s in stored), FIGURE8_INS_ROWS)


    def test_graceful_restarts_during_a_live_stream_drain_it_at_once(self):
        ihdst, ins = flight("yaw-only")
        server = Server()
        data, port = server.data, server.port
        out_path, err_path = (os.path.join(SCRATCH, "drain." + x) for x in ("out", "err"))
        with open(out_path, "w") as out_file, open(err_path, "w") as err_file:
            client = subprocess.Popen([STARREF, "stream", "--server", f"127.0.0.1:{port}", "--ihdst", ihdst, "--ins", ins,
                                       "--eop", EOP, "--rate", "10", "--batch-samples", "25", "--retry-for", "30"],
                                      stdout=out_file, stderr=err_file)
            stop_seconds = []
            for _ in range(3):
                time.sleep(1.5)
                start = time.monotonic()
                self.assertEqual(server.stop(), 0)  # SIGTERM; the grace period is 5 s
                stop_seconds.append(time.monotonic() - start)
                server = Server(data=data, port=port)
            self.assertEqual(client.wait(timeout=120), 3)  # yaw-only: VERDICT_NOT_OBSERVABLE
        server.stop()
        with open(err_path) as f:
            err = f.read()
        with open(out_path) as f:
            summary = json.loads(f.read().strip().splitlines()[-1])
        # Drained, not cut off at the deadline: the stream ends once its batches are acknowledged.
        # A stream the drain did not end would hold the server for half the 5 s grace (2.5 s) first.
        self.assertLess(max(stop_seconds), 2.4, stop_seconds)
        self.assertEqual(err.count("shutting down"), 3, err)
        assert_same_summary(self, without_ids(summary), offline(ihdst, ins))


class RestartTest(unittest.TestCase):
    def restart_keeps_the_running_estimate(self, how):
        ihdst, ins = flight("figure8")
        batches = read_batches(ihdst, ins, per_batch=100)
        server = Server()
        sid = create(server.stub, "restart-" + how)
        half = len(batches) // 2
        self.assertEqual(stream_until_error(server.stub, sid, batches[:half]), (half, None))
        before = latest_estimate(server.stub, sid)
        before_counts = counts(server.stub, sid)
        if how == "graceful":
            self.assertEqual(server.stop(), 0)
        else:
            server.kill()
        server = Server(data=server.data)
        try:
            self.assertEqual(counts(server.stub, sid), before_counts)
            after = latest_estimate(server.stub, sid)
            self.assertEqual(after.epochs, before.epochs)
            self.assertEqual(after.highest_sequence, half)
            for field in ("installation_error_deg", "misalignment_error_deg"):
                for a in ("roll", "pitch", "yaw"):
                    self.assertLessEqual(abs(getattr(getattr(after, field), a) - getattr(getattr(before, field), a)),
                                         1e-9, f"{field}.{a}")
            self.assertEqual(after, before)
            self.assertEqual(open_ack(server.stub, sid), half)
            # Resending what is stored is acknowledged and not applied twice.
            self.assertEqual(stream_until_error(server.stub, sid, batches[half - 3:half]), (half, None))
            self.assertEqual(counts(server.stub, sid), before_counts)
            self.assertEqual(stream_until_error(server.stub, sid, batches[half:]), (len(batches), None))
            assert_finalizes_as_offline(self, server.stub, sid, ihdst, ins)
        finally:
            server.stop()

    def test_graceful_restart_keeps_the_running_estimate(self):
        self.restart_keeps_the_running_estimate("graceful")

    def test_crash_keeps_the_running_estimate(self):
        self.restart_keeps_the_running_estimate("kill")

    def test_two_streams_of_one_session_survive_a_crash_in_commit_order(self):
        """IHDST and INS from two ground-station processes into one session, concurrently."""
        ihdst, ins = flight("figure8")
        batches = read_batches(ihdst, ins, per_batch=100)
        only = {"ihdst": [], "ins": []}
        for b in batches:
            for kind in only:
                if len(getattr(b, kind).time_ns) == 0:
                    continue  # sequences of a stream may skip numbers; they only increase
                one = pb.SampleBatch(sequence=b.sequence)
                getattr(one, kind).CopyFrom(getattr(b, kind))
                only[kind].append(one)
        server = Server()
        sid = create(server.stub, "two-streams")

        def feed(kind, part, out):
            def requests():
                yield pb.StreamSamplesRequest(open=pb.StreamOpen(session_id=sid, stream_id=kind))
                for b in part:
                    yield pb.StreamSamplesRequest(batch=b)
            try:
                out[kind] = max((r.ack.highest_sequence for r in server.stub.StreamSamples(requests(), timeout=120)
                                 if r.HasField("ack")), default=0)
            except grpc.RpcError as e:
                out[kind] = e

        import threading
        half = {k: len(v) // 2 for k, v in only.items()}
        acked = {}
        threads = [threading.Thread(target=feed, args=(k, only[k][:half[k]], acked)) for k in only]
        for t in threads:
            t.start()
        for t in threads:
            t.join()
        self.assertEqual(acked, {k: only[k][half[k] - 1].sequence for k in only})
        before = counts(server.stub, sid)
        server.kill()
        server = Server(data=server.data)
        try:
            self.assertEqual(counts(server.stub, sid), before)
            for kind in only:
                def requests(kind=kind):
                    yield pb.StreamSamplesRequest(open=pb.StreamOpen(session_id=sid, stream_id=kind))
                self.assertEqual(next(iter(server.stub.StreamSamples(requests(), timeout=10))).ack.highest_sequence,
                                 only[kind][half[kind] - 1].sequence)
            threads = [threading.Thread(target=feed, args=(k, only[k][half[k]:], acked)) for k in only]
            for t in threads:
                t.start()
            for t in threads:
                t.join()
            self.assertEqual(acked, {k: only[k][-1].sequence for k in only})
            self.assertEqual(counts(server.stub, sid)[3:], (FIGURE8_IHDST_ROWS, FIGURE8_INS_ROWS))
            assert_finalizes_as_offline(self, server.stub, sid, ihdst, ins)
        finally:
            server.stop()

    def test_several_flights_across_restarts_and_deleted_stays_deleted(self):
        flights = {"figure8": flight("figure8"), "yaw-only": flight("yaw-only")}
        batches = {name: read_batches(*files, per_batch=200) for name, files in flights.items()}
        server = Server()
        data = server.data
        sids = {name: create(server.stub, name) for name in flights}
        doomed = create(server.stub, "doomed")
        stream_until_error(server.stub, doomed, batches["yaw-only"][:3])
        finished = create(server.stub, "finished-before")
        stream_until_error(server.stub, finished, batches["yaw-only"])
        finished_summary = server.stub.FinalizeSession(pb.FinalizeSessionRequest(session_id=finished), timeout=60).summary
        for name, sid in sids.items():
            stream_until_error(server.stub, sid, batches[name][:len(batches[name]) // 3])
        server.stub.DeleteSession(pb.DeleteSessionRequest(session_id=doomed), timeout=10)
        server.kill()
        for round_ in (2, 3):  # two more thirds, each after a restart
            server = Server(data=data)
            listed = {s.session_id for s in server.stub.ListSessions(pb.ListSessionsRequest(page_size=100),
                                                                     timeout=10).sessions}
            self.assertEqual(listed, set(sids.values()) | {finished})
            with self.assertRaises(grpc.RpcError) as gone:
                server.stub.GetSession(pb.GetSessionRequest(session_id=doomed), timeout=10)
            self.assertEqual(gone.exception.code(), grpc.StatusCode.NOT_FOUND)
            self.assertEqual(server.stub.GetSummary(pb.GetSummaryRequest(session_id=finished), timeout=10).summary,
                             finished_summary)
            for name, sid in sids.items():
                b = batches[name]
                resume = open_ack(server.stub, sid)
                self.assertEqual(resume, len(b) * (round_ - 1) // 3)
                end = len(b) * round_ // 3 if round_ < 3 else len(b)
                self.assertEqual(stream_until_error(server.stub, sid, b[resume:end]), (end, None))
            if round_ == 2:
                self.assertEqual(server.stop(), 0)
        try:
            for name, sid in sids.items():
                assert_finalizes_as_offline(self, server.stub, sid, *flights[name])
            new = create(server.stub, "after")
            self.assertNotIn(new, set(sids.values()) | {finished, doomed})
        finally:
            server.stop()


class FailureTest(unittest.TestCase):
    def test_a_full_disk_is_loud_and_keeps_what_was_acknowledged(self):
        ihdst, ins = flight("figure8")
        batches = read_batches(ihdst, ins, per_batch=100)
        server = Server("--max-store-mb", "1", "--http-listen", "127.0.0.1:0")
        data = server.data
        self.assertEqual(readyz(server), 200)
        small = create(server.stub, "small")
        yaw_batches = read_batches(*flight("yaw-only"), per_batch=500)[:2]
        self.assertEqual(stream_until_error(server.stub, small, yaw_batches), (2, None))
        small_counts = counts(server.stub, small)
        sid = create(server.stub, "fills-the-disk")
        acked, error = stream_until_error(server.stub, sid, batches)
        self.assertIsNotNone(error, "1 MiB should not hold the whole flight")
        self.assertEqual(error.code(), grpc.StatusCode.UNAVAILABLE)
        self.assertIn("starref.db", error.details())
        self.assertIn("full", error.details())
        self.assertGreater(acked, 0)
        # The server goes on: reads work, the other session is as it was, a retry is refused the same way.
        self.assertEqual(counts(server.stub, small), small_counts)
        self.assertEqual(open_ack(server.stub, sid), acked)
        _, again = stream_until_error(server.stub, sid, batches[acked:acked + 5])
        self.assertEqual(again.code(), grpc.StatusCode.UNAVAILABLE)
        state = counts(server.stub, sid)
        # Said once an episode, with the cause, however many writes failed (a small write may still
        # fit, which ends one: said too); not ready while it lasts.
        said = [l for l in server.log if "store: writes" in l]
        self.assertTrue(said and "writes fail: " in said[0] and "starref.db" in said[0] and "full" in said[0], said)
        self.assertEqual([("succeed again" in l) for l in said], [i % 2 == 1 for i in range(len(said))], said)
        self.assertLessEqual(len(said), 5, said)
        self.assertEqual(readyz(server), 503)
        self.assertEqual(state[3], sum(len(b.ihdst.time_ns) for b in batches[:acked]))
        self.assertEqual(state[4], sum(len(b.ins.time_ns) for b in batches[:acked]))
        server.kill()
        stored = stored_batches(data, sid)  # the database is readable by another program
        self.assertEqual([s[1] for s in stored], list(range(1, acked + 1)))
        db = sqlite3.connect(os.path.join(data, "starref.db"))
        self.assertEqual(db.execute("PRAGMA integrity_check").fetchone()[0], "ok")
        db.close()
        # With room again, the flight resumes where the acknowledgements stopped.
        server = Server(data=data)
        try:
            self.assertEqual(counts(server.stub, sid), state)
            self.assertEqual(counts(server.stub, small), small_counts)
            self.assertEqual(stream_until_error(server.stub, sid, batches[acked:]), (len(batches), None))
            self.assertEqual(counts(server.stub, sid)[3:], (FIGURE8_IHDST_ROWS, FIGURE8_INS_ROWS))
        finally:
            server.stop()

    def refusal(self, data, *extra):
        code, out = Server(*extra, data=data, wait=False).failure()
        self.assertNotEqual(code, 0, out)
        return out

    def test_a_second_server_on_the_same_directory_is_refused(self):
        server = Server()
        try:
            out = self.refusal(server.data)
            self.assertIn(os.path.join(server.data, "starref.lock"), out)
            self.assertTrue(create(server.stub, "still-served"))  # the first server goes on
        finally:
            server.stop()

    def test_a_corrupt_or_foreign_database_is_refused_naming_the_file(self):
        corrupt = os.path.join(SCRATCH, "corrupt")
        os.makedirs(corrupt, exist_ok=True)
        with open(os.path.join(corrupt, "starref.db"), "wb") as f:
            f.write(b"this is not a database" * 100)
        out = self.refusal(corrupt)
        self.assertIn(os.path.join(corrupt, "starref.db"), out)
        with open(os.path.join(corrupt, "starref.db"), "rb") as f:
            self.assertEqual(f.read(22), b"this is not a database")

        future = os.path.join(SCRATCH, "future")
        os.makedirs(future, exist_ok=True)
        db = sqlite3.connect(os.path.join(future, "starref.db"))
        db.execute("PRAGMA user_version = 99")
        db.close()
        out = self.refusal(future)
        self.assertIn(os.path.join(future, "starref.db"), out)
        self.assertIn("99", out)

    def test_a_read_only_data_directory_is_refused_naming_the_file(self):
        server = Server()
        data = server.data
        sid = create(server.stub, "kept")
        self.assertEqual(server.stop(), 0)
        if os.geteuid() == 0:  # root writes anywhere: a read-only bind mount in a private namespace
            r = subprocess.run(["unshare", "--mount", "sh", "-c",
                                f'mount --bind "{data}" "{data}" && mount -o remount,bind,ro "{data}" && '
                                f'exec "{SERVER}" --listen 127.0.0.1:0 --data-dir "{data}" --eop "{EOP}"'],
                               capture_output=True, text=True, timeout=30)
            code, out = r.returncode, r.stderr
        else:
            os.chmod(data, 0o555)
            try:
                code, out = Server(data=data, wait=False).failure()
            finally:
                os.chmod(data, 0o755)
        self.assertNotEqual(code, 0, out)
        self.assertIn(data, out)
        server = Server(data=data)  # and nothing was harmed
        try:
            self.assertEqual(counts(server.stub, sid)[0], pb.SESSION_STATE_ACTIVE)
        finally:
            server.stop()


if __name__ == "__main__":
    harness.main()
