#!/usr/bin/python3
"""Integration tests of starref-server: the real server on 127.0.0.1, driven by the real `starref`
client and, to prove the API from another language, by Python stubs generated here from the proto
(Debian's protoc with /usr/bin/grpc_python_plugin; python3-grpcio).

  service_test.py BUILD_DIR SOURCE_DIR SCRATCH_DIR
"""
import json
import math
import os
import subprocess
import time
import unittest

import harness
from harness import (DATA, EOP, SCRATCH, SOURCE, STARREF, Server, cli, flight, pb, read_batches, simulated, stream,
                     without_ids)
import grpc  # noqa: E402


class ThroughTheCommandLine(unittest.TestCase):
    @classmethod
    def setUpClass(cls):
        cls.server = Server()

    @classmethod
    def tearDownClass(cls):
        cls.server.stop()

    def test_submit_gives_exactly_the_offline_numbers(self):
        ihdst, ins = flight("figure8")
        remote = json.loads(cli("submit", "--server", self.server.address, "--ihdst", ihdst, "--ins", ins,
                                "--eop", EOP, "--flight-id", "fig8").stdout)
        offline = json.loads(cli("estimate", "--ihdst", ihdst, "--ins", ins, "--eop", EOP).stdout)
        self.assertEqual(remote["flight_id"], "fig8")
        self.assertTrue(remote["session_id"])
        self.assertEqual(without_ids(remote), offline)

    def test_submit_with_time_offset_and_outliers_matches_offline_too(self):
        ihdst, ins = simulated("offset", "--seed", "4", "--ins-time-offset-s", "0.01", "--outlier-fraction", "0.02")
        args = ["--ihdst", ihdst, "--ins", ins, "--eop", EOP, "--estimate-time-offset", "--method", "mle"]
        remote = json.loads(cli("submit", "--server", self.server.address, *args).stdout)
        offline = json.loads(cli("estimate", *args).stdout)
        self.assertEqual(without_ids(remote), offline)
        self.assertAlmostEqual(remote["time_offset_s"], 0.01, delta=2e-4)

    def test_stream_gives_running_estimates_that_converge_to_the_final_summary(self):
        ihdst, ins = flight("figure8")
        lines = cli("stream", "--server", self.server.address, "--ihdst", ihdst, "--ins", ins, "--eop", EOP,
                    "--flight-id", "live").stdout.strip().splitlines()
        estimates = [json.loads(l) for l in lines[:-1]]
        summary = json.loads(lines[-1])
        self.assertGreater(len(estimates), 20)
        paired = [e["epochs"]["paired"] for e in estimates]
        self.assertEqual(paired, sorted(paired))
        self.assertEqual(estimates[0]["observability"] != "OBSERVABILITY_OK" or paired[0] > 100, True)
        last = estimates[-1]
        self.assertEqual(last["observability"], "OBSERVABILITY_OK")
        for key in ("installation_error_deg", "misalignment_error_deg"):
            for a in ("roll", "pitch", "yaw"):
                sigma = summary[key.replace("_deg", "_sigma_deg")][a]
                self.assertLess(abs(last[key][a] - summary[key][a]), 0.5 * sigma, f"{key}.{a}")
        offline = json.loads(cli("estimate", "--ihdst", ihdst, "--ins", ins, "--eop", EOP).stdout)
        self.assertEqual(without_ids(summary), offline)

    def test_two_sessions_at_once_do_not_disturb_each_other(self):
        a = flight("figure8")
        b = simulated("second", "--seed", "9", "--profile", "aircraft")
        procs = [subprocess.Popen([STARREF, "submit", "--server", self.server.address, "--ihdst", f[0], "--ins", f[1],
                                   "--eop", EOP, "--batch-samples", "200"], stdout=subprocess.PIPE, text=True)
                 for f in (a, b)]
        outs = [json.loads(p.communicate(timeout=120)[0]) for p in procs]
        for f, remote in zip((a, b), outs):
            offline = json.loads(cli("estimate", "--ihdst", f[0], "--ins", f[1], "--eop", EOP).stdout)
            self.assertEqual(without_ids(remote), offline)

    def test_convert_on_the_server_gives_the_offline_file(self):
        sample = os.path.join(SOURCE, "data", "samples", "figure8-first-10s.csv")
        remote, local = os.path.join(SCRATCH, "convert-remote.csv"), os.path.join(SCRATCH, "convert-local.csv")
        cli("convert", "--in", sample, "--out", remote, "--eop", EOP, "--server", self.server.address)
        cli("convert", "--in", sample, "--out", local, "--eop", EOP)
        with open(remote) as a, open(local) as b:
            self.assertEqual(a.read(), b.read())

    def test_sessions_summary_errors_and_delete(self):
        ihdst, ins = flight("figure8")
        remote = json.loads(cli("submit", "--server", self.server.address, "--ihdst", ihdst, "--ins", ins,
                                "--eop", EOP, "--flight-id", 'listed "quoted" \\ name').stdout)
        sid = remote["session_id"]
        listed = [json.loads(l) for l in cli("sessions", "list", "--server", self.server.address).stdout.splitlines()]
        mine = [s for s in listed if s["session_id"] == sid]
        self.assertEqual(len(mine), 1)
        self.assertEqual(mine[0]["flight_id"], 'listed "quoted" \\ name')
        self.assertEqual(mine[0]["state"], "SESSION_STATE_FINALIZED")
        self.assertEqual(json.loads(cli("summary", "--session", sid, "--server", self.server.address).stdout), remote)
        errors_path = os.path.join(SCRATCH, "errors-remote.csv")
        offline_path = os.path.join(SCRATCH, "errors-offline.csv")
        cli("errors", "--session", sid, "--server", self.server.address, "--out", errors_path)
        cli("estimate", "--ihdst", ihdst, "--ins", ins, "--eop", EOP, "--errors-out", offline_path)
        with open(errors_path) as f1, open(offline_path) as f2:
            self.assertEqual(f1.read(), f2.read())
        cli("sessions", "delete", sid, "--server", self.server.address)
        r = cli("sessions", "get", sid, "--server", self.server.address, check=False)
        self.assertEqual(r.returncode, 1)
        self.assertIn("NOT_FOUND", r.stderr)


class FromPython(unittest.TestCase):
    @classmethod
    def setUpClass(cls):
        cls.server = Server("--max-batch-samples", "5000")
        cls.stub = cls.server.stub

    @classmethod
    def tearDownClass(cls):
        cls.server.stop()

    def create(self, **config):
        return self.stub.CreateSession(pb.CreateSessionRequest(config=pb.SessionConfig(**config)), timeout=10).session

    def test_a_whole_session(self):
        ihdst, ins = flight("figure8")
        s = self.create(flight_id="py", time_scale=pb.TIME_SCALE_GPS)
        self.assertEqual(s.state, pb.SESSION_STATE_ACTIVE)
        responses = stream(self.stub, s.session_id, read_batches(ihdst, ins), references=True)
        acks = [r.ack.highest_sequence for r in responses if r.HasField("ack")]
        self.assertEqual(acks[0], 0)
        self.assertEqual(acks[-1], len(read_batches(ihdst, ins)))
        refs = [r.references for r in responses if r.HasField("references")]
        self.assertEqual(sum(len(r.time_ns) for r in refs), 7475)
        # q_ns is a unit quaternion with w >= 0 and its Euler angles match the INS to within ~1 deg.
        r0 = refs[-1]
        self.assertAlmostEqual(r0.q_ns_w[0] ** 2 + r0.q_ns_x[0] ** 2 + r0.q_ns_y[0] ** 2 + r0.q_ns_z[0] ** 2, 1, delta=1e-12)
        self.assertGreaterEqual(r0.q_ns_w[0], 0)
        summary = self.stub.FinalizeSession(pb.FinalizeSessionRequest(session_id=s.session_id), timeout=60).summary
        self.assertEqual(summary.epochs.paired, 7475)
        self.assertEqual(summary.observability, pb.OBSERVABILITY_OK)
        again = self.stub.GetSummary(pb.GetSummaryRequest(session_id=s.session_id), timeout=10).summary
        self.assertEqual(again, summary)
        pages = list(self.stub.ListAttitudeErrors(pb.ListAttitudeErrorsRequest(session_id=s.session_id, page_size=1000), timeout=30))
        self.assertEqual(len(pages), 8)
        after = [v for p in pages for v in p.errors.after_roll_deg]
        mean = sum(after) / len(after)
        std = math.sqrt(sum((v - mean) ** 2 for v in after) / (len(after) - 1))
        self.assertAlmostEqual(std, summary.ame_after_deg.roll.std, delta=1e-6)
        # The same numbers as the offline command (the session uses the server's --eop table).
        offline = json.loads(cli("estimate", "--ihdst", ihdst, "--ins", ins, "--eop", EOP).stdout)
        for key in ("installation_error_deg", "misalignment_error_deg"):
            for a in ("roll", "pitch", "yaw"):
                self.assertEqual(getattr(getattr(summary, key), a), offline[key][a])

    def test_a_late_watcher_gets_the_current_estimate_at_once(self):
        ihdst, ins = flight("figure8")
        s = self.create(flight_id="watched")
        stream(self.stub, s.session_id, read_batches(ihdst, ins)[:5])
        start = time.monotonic()
        watch = self.stub.WatchSession(pb.WatchSessionRequest(session_id=s.session_id), timeout=10)
        first = next(watch)
        # No batch follows, so an estimate that waited for the next one would never come (the call
        # would end at its 10 s deadline): any answer well inside it is the current estimate.
        self.assertLess(time.monotonic() - start, 5.0)
        self.assertGreater(first.epochs.paired, 0)
        self.assertEqual(first.highest_sequence, 5)
        watch.cancel()

    def test_health_is_served(self):
        check = self.server.channel.unary_unary("/grpc.health.v1.Health/Check",
                                                request_serializer=lambda x: x, response_deserializer=lambda x: x)
        self.assertEqual(check(b"", timeout=5), b"\x08\x01")  # status: SERVING
        # The client's probe (container health checks run it): SERVING and exit 0; a service the
        # server does not know, or no server at all, exit 1.
        r = cli("health", "--server", self.server.address)
        self.assertEqual(r.stdout, "SERVING\n")
        r = cli("health", "--server", self.server.address, "--service", "no.such.Service", check=False)
        self.assertEqual(r.returncode, 1)
        self.assertIn("NOT_FOUND", r.stderr)
        import socket
        with socket.socket() as s:  # a port that nothing listens on
            s.bind(("127.0.0.1", 0))
            free = s.getsockname()[1]
        r = cli("health", "--server", f"127.0.0.1:{free}", "--call-deadline-s", "2", check=False)
        self.assertEqual(r.returncode, 1)
        self.assertRegex(r.stderr, "UNAVAILABLE|DEADLINE_EXCEEDED")

    def session_state(self, sid):
        s = self.stub.GetSession(pb.GetSessionRequest(session_id=sid), timeout=10).session
        return (s.epochs.paired, s.epochs.unpaired, s.ihdst_samples, s.ins_samples)

    def test_bad_requests_get_precise_statuses_and_leave_the_session_as_it_was(self):
        ihdst, ins = flight("figure8")
        good = read_batches(ihdst, ins, per_batch=100)
        s = self.create(flight_id="bad")
        stream(self.stub, s.session_id, good[:3])
        before = self.session_state(s.session_id)

        def batch(mutate):
            b = pb.SampleBatch()
            b.CopyFrom(good[3])
            mutate(b)
            return b

        def set_index(col, i, v):
            col[i] = v

        cases = [
            ("nan quaternion", batch(lambda b: set_index(b.ihdst.q_is_w, 7, float("nan"))),
             grpc.StatusCode.INVALID_ARGUMENT, "batch.ihdst[7].q_is.w = nan"),
            ("non-unit quaternion", batch(lambda b: set_index(b.ihdst.q_is_w, 2, 0.9 * b.ihdst.q_is_w[2])),
             grpc.StatusCode.INVALID_ARGUMENT, "batch.ihdst[2].q_is norm"),
            ("latitude 91", batch(lambda b: set_index(b.ins.lat_deg, 11, 91.0)),
             grpc.StatusCode.INVALID_ARGUMENT, "batch.ins[11].lat_deg = 91"),
            ("times out of order", batch(lambda b: set_index(b.ins.time_ns, 5, b.ins.time_ns[4])),
             grpc.StatusCode.INVALID_ARGUMENT, "batch.ins[5].time_ns"),
            ("empty batch", pb.SampleBatch(sequence=4), grpc.StatusCode.INVALID_ARGUMENT, "has no samples"),
            ("column lengths", batch(lambda b: b.ins.alt_m.pop()), grpc.StatusCode.INVALID_ARGUMENT, "batch.ins.alt_m has"),
        ]
        oversize = pb.SampleBatch(sequence=4)
        for k in range(6000):
            oversize.ins.time_ns.append(good[3].ins.time_ns[-1] + 1000 * (k + 1))
        cases.append(("over the size limit", oversize, grpc.StatusCode.RESOURCE_EXHAUSTED, "the limit is 5000"))
        for name, b, code, text in cases:
            with self.subTest(name):
                with self.assertRaises(grpc.RpcError) as ctx:
                    stream(self.stub, s.session_id, [b])
                self.assertEqual(ctx.exception.code(), code, ctx.exception.details())
                self.assertIn(text, ctx.exception.details())
                self.assertEqual(self.session_state(s.session_id), before)
        # Unknown session, unknown enum value, samples after finalisation.
        with self.assertRaises(grpc.RpcError) as ctx:
            stream(self.stub, "no-such-session", good[:1])
        self.assertEqual(ctx.exception.code(), grpc.StatusCode.NOT_FOUND)
        with self.assertRaises(grpc.RpcError) as ctx:
            self.create(time_scale=99)
        self.assertEqual(ctx.exception.code(), grpc.StatusCode.INVALID_ARGUMENT)
        self.assertIn("config.time_scale = 99", ctx.exception.details())
        self.stub.FinalizeSession(pb.FinalizeSessionRequest(session_id=s.session_id), timeout=30)
        with self.assertRaises(grpc.RpcError) as ctx:
            stream(self.stub, s.session_id, good[3:4])
        self.assertEqual(ctx.exception.code(), grpc.StatusCode.FAILED_PRECONDITION)
        # A batch already held is acknowledged and not applied twice.
        s2 = self.create(flight_id="dup")
        stream(self.stub, s2.session_id, good[:2])
        state = self.session_state(s2.session_id)
        acks = [r.ack.highest_sequence for r in stream(self.stub, s2.session_id, good[:2]) if r.HasField("ack")]
        # The open's ack, then the resent batches' (one ack each, or one for both when the second
        # was already waiting: acks are cumulative, api.md), all saying 2.
        self.assertIn(len(acks), (2, 3), acks)
        self.assertEqual(set(acks), {2}, acks)
        self.assertEqual(self.session_state(s2.session_id), state)

    def test_survives_clients_that_vanish_or_never_read(self):
        ihdst, ins = flight("figure8")
        batches = read_batches(ihdst, ins, per_batch=50)
        s = self.create(flight_id="rude", estimate_every_batches=1)
        # Disconnects mid-stream.
        def some():
            yield pb.StreamSamplesRequest(open=pb.StreamOpen(session_id=s.session_id))
            for b in batches[:10]:
                yield pb.StreamSamplesRequest(batch=b)
            time.sleep(0.2)
        call = self.stub.StreamSamples(some(), timeout=10)
        next(call)
        call.cancel()
        # Never reads its responses: sends everything again from the start (what the server holds
        # is acknowledged, not applied twice) as fast as flow control lets it, then goes away.
        def many():
            yield pb.StreamSamplesRequest(open=pb.StreamOpen(session_id=s.session_id, send_references=True))
            for b in batches:
                yield pb.StreamSamplesRequest(batch=b)
        call2 = self.stub.StreamSamples(many(), timeout=10)
        time.sleep(1.0)
        call2.cancel()
        time.sleep(0.2)
        # The server is still there and the session still answers.
        self.assertGreaterEqual(self.session_state(s.session_id)[2], 0)
        summary = self.stub.FinalizeSession(pb.FinalizeSessionRequest(session_id=s.session_id), timeout=30).summary
        self.assertGreater(summary.epochs.paired, 0)


if __name__ == "__main__":
    harness.main()
