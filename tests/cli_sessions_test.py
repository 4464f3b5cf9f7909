#!/usr/bin/python3
"""The command line with live sessions, through the real `starref` and the real server on
127.0.0.1: the text format, watch until finalisation, an interrupted or broken stream taken up by
the very commands it prints, submit cleaning up after a bad row, the session listing, errors to
stdout.

  cli_sessions_test.py BUILD_DIR SOURCE_DIR SCRATCH_DIR
"""
import datetime
import json
import os
import re
import shlex
import signal
import subprocess
import time
import unittest

import harness
from harness import EOP, SCRATCH, STARREF, Server, cli, flight, simulated, without_ids
from loopback_proxy import LoopbackProxy

# The figure-8 flight lasts 299 s: at 30 times real time a stream takes about 10 s.
REPLAY_RATE = "30"


def first_line(proc, timeout=60):
    """The first line a process prints on stdout (its first running estimate)."""
    deadline = time.monotonic() + timeout
    line = proc.stdout.readline()
    if not line or time.monotonic() > deadline:
        ended = proc.poll()
        said = proc.stderr.read() if ended is not None else "(still running)"
        raise AssertionError(f"no line from {' '.join(proc.args)} (exit {ended}): {said}")
    return line


def printed_command(stderr, label):
    """The command a stopped stream printed after `label:` (resume, finalize, delete), as argv."""
    m = re.search(rf"^  {label}: +(starref .*)$", stderr, re.M)
    if m is None:
        raise AssertionError(f"no {label} command in: {stderr}")
    argv = shlex.split(m.group(1))
    return [STARREF, *argv[1:]]


class LiveSessions(unittest.TestCase):
    @classmethod
    def setUpClass(cls):
        cls.server = Server()
        cls.ihdst, cls.ins = flight("figure8")
        cls.offline = json.loads(cli("estimate", "--ihdst", cls.ihdst, "--ins", cls.ins, "--eop", EOP).stdout)

    @classmethod
    def tearDownClass(cls):
        cls.server.stop()

    def stream(self, *extra):
        return subprocess.Popen([STARREF, "stream", "--server", self.server.address, "--ihdst", self.ihdst, "--ins",
                                 self.ins, "--eop", EOP, *extra], stdout=subprocess.PIPE, stderr=subprocess.PIPE,
                                text=True)

    def interrupted_stream(self, flight_id):
        """A stream stopped by SIGINT after its first estimates: its session id and stderr."""
        streaming = self.stream("--rate", REPLAY_RATE, "--flight-id", flight_id)
        sid = json.loads(first_line(streaming))["session_id"]
        time.sleep(1)
        streaming.send_signal(signal.SIGINT)
        _, err = streaming.communicate(timeout=60)
        self.assertEqual(streaming.returncode, 130, err)
        self.assertIn(f"session {sid} is kept", err)
        return sid, err

    def sessions(self):
        return {s["session_id"]: s for s in map(json.loads, cli("sessions", "list", "--server",
                                                                 self.server.address).stdout.splitlines())}

    def test_text_gives_the_verdict_first_angles_with_sigma_in_arcseconds_and_a_table(self):
        text = cli("estimate", "--ihdst", self.ihdst, "--ins", self.ins, "--eop", EOP, "--format", "text").stdout
        lines = text.splitlines()
        self.assertEqual(lines[0], "Verdict: OK")
        x = next(l for l in lines if l.strip().startswith("X installation"))
        # roll +0.057…° written with six decimals and σ in arcseconds: the JSON's numbers, converted.
        roll = self.offline["installation_error_deg"]["roll"]
        sigma_arcsec = self.offline["installation_error_sigma_deg"]["roll"] * 3600
        self.assertIn(f"roll {roll:+11.6f}° ±{sigma_arcsec:6.2f}″", x)
        self.assertIn("INS time offset", text)
        self.assertRegex(text, r"INS time offset +\+0\.000 ms \(given\)")
        self.assertRegex(text, r"before roll +7475 ")
        self.assertIn("p95 |.|", text)
        # Not observable: the verdict and its reasons come first, and the exit status is 3.
        yaw_ihdst, yaw_ins = flight("yaw-only")
        r = cli("estimate", "--ihdst", yaw_ihdst, "--ins", yaw_ins, "--eop", EOP, "--format", "text", exit_code=3)
        lines = r.stdout.splitlines()
        self.assertTrue(lines[0].startswith("Verdict: NOT_OBSERVABLE — not to be trusted"), lines[0])
        self.assertTrue(lines[1].startswith("  - "), lines[1])
        # JSON stays one line, the summary's contract.
        r = cli("estimate", "--ihdst", self.ihdst, "--ins", self.ins, "--eop", EOP, "--format", "json")
        self.assertEqual(len(r.stdout.splitlines()), 1)
        self.assertEqual(json.loads(r.stdout), self.offline)
        r = cli("estimate", "--ihdst", self.ihdst, "--ins", self.ins, "--format", "yaml", check=False)
        self.assertEqual(r.returncode, 1)
        self.assertIn('--format = "yaml"; must be json or text', r.stderr)

    def test_watch_follows_a_stream_and_ends_with_its_final_estimate(self):
        streaming = self.stream("--rate", REPLAY_RATE, "--flight-id", "watched")
        sid = json.loads(first_line(streaming))["session_id"]
        watch = subprocess.Popen([STARREF, "watch", "--server", self.server.address, "--session", sid],
                                 stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)
        out, err = streaming.communicate(timeout=120)
        self.assertEqual(streaming.returncode, 0, err)
        summary = json.loads(out.splitlines()[-1])
        watched, werr = watch.communicate(timeout=60)
        self.assertEqual(watch.returncode, 0, werr)
        estimates = [json.loads(l) for l in watched.splitlines()]
        self.assertGreater(len(estimates), 3)
        self.assertTrue(estimates[-1]["final"])
        self.assertEqual(estimates[-1]["epochs"]["paired"], summary["epochs"]["paired"])
        self.assertEqual(estimates[-1]["installation_error_deg"], summary["installation_error_deg"])
        # Nothing shown that was not computed: running estimates carry no percentiles, the final one does.
        for e in estimates[:-1]:
            self.assertFalse(e.get("final", False))
            self.assertNotIn("p95_abs", e["ame_after_deg"]["yaw"])
            self.assertIn("rms", e["ame_after_deg"]["yaw"])
        self.assertIn("p95_abs", estimates[-1]["ame_after_deg"]["yaw"])
        self.assertEqual(without_ids(summary), self.offline)
        # The text watch of a finalised session shows the final table once and ends.
        text = cli("watch", "--server", self.server.address, "--session", sid, "--format", "text").stdout
        self.assertIn(f"Session {sid} — final estimate, verdict so far: OK", text)

    def test_an_interrupted_stream_keeps_its_batches_and_its_printed_commands_work(self):
        sid, err = self.interrupted_stream("interrupted")
        kept = self.sessions()[sid]
        self.assertEqual(kept["state"], "SESSION_STATE_ACTIVE")
        self.assertGreater(kept["epochs"]["paired"], 0)
        self.assertLess(kept["epochs"]["paired"], 7475)
        # The resume command as printed (the same stream with --session) completes the flight: the
        # summary is the offline one, each acknowledged batch kept once.
        resume = printed_command(err, "resume")
        self.assertIn("--session", resume)
        r = subprocess.run(resume, capture_output=True, text=True, timeout=180)
        self.assertEqual(r.returncode, 0, r.stderr)
        self.assertEqual(without_ids(json.loads(r.stdout.splitlines()[-1])), self.offline)

        # Interrupted again, and finalised as printed: the summary of the epochs it holds.
        sid, err = self.interrupted_stream("finalised-early")
        held = self.sessions()[sid]
        r = subprocess.run(printed_command(err, "finalize"), capture_output=True, text=True, timeout=120)
        self.assertIn(r.returncode, (0, 3), r.stderr)
        summary = json.loads(r.stdout)
        self.assertEqual(summary["session_id"], sid)
        # The listing counts the live pass's epochs; the final pass pairs those and any whose INS
        # bracket had not yet arrived, never more than the IHDST samples held.
        self.assertGreaterEqual(summary["epochs"]["paired"], held["epochs"]["paired"])
        self.assertLessEqual(summary["epochs"]["paired"], held["ihdst_samples"])
        self.assertEqual(self.sessions()[sid]["state"], "SESSION_STATE_FINALIZED")
        r = subprocess.run(printed_command(err, "delete"), capture_output=True, text=True, timeout=60)
        self.assertEqual(r.returncode, 0, r.stderr)
        self.assertNotIn(sid, self.sessions())

    def test_submit_deletes_the_session_it_made_when_a_row_is_bad(self):
        bad = os.path.join(SCRATCH, "figure8-bad-row.ins.csv")
        with open(self.ins) as src, open(bad, "w") as dst:
            for n, line in enumerate(src, 1):
                fields = line.split(",")
                dst.write(",".join([fields[0], "north", *fields[2:]]) if n == 20000 else line)
        before = set(self.sessions())
        r = cli("submit", "--server", self.server.address, "--ihdst", self.ihdst, "--ins", bad, "--eop", EOP,
                check=False)
        self.assertEqual(r.returncode, 1)
        self.assertRegex(r.stderr, r"starref submit: deleted session \S+, which this submit had created")
        self.assertRegex(r.stderr, r"figure8-bad-row.ins.csv:20000:2 \(\w+\): \"north\" is not a number")
        self.assertEqual(set(self.sessions()), before)

    def test_sessions_list_and_errors_to_stdout(self):
        started = datetime.datetime.now(datetime.timezone.utc)
        summary = json.loads(cli("submit", "--server", self.server.address, "--ihdst", self.ihdst, "--ins", self.ins,
                                 "--eop", EOP, "--flight-id", "listed").stdout)
        s = self.sessions()[summary["session_id"]]
        created = datetime.datetime.fromisoformat(s["created_utc"].replace("Z", "+00:00"))
        self.assertLess(abs((created - started).total_seconds()), 60)
        self.assertEqual(s["first_epoch_utc"], summary["first_epoch_utc"])
        self.assertEqual(s["last_epoch_utc"], summary["last_epoch_utc"])
        self.assertEqual(s["verdict"], "VERDICT_OK")
        self.assertEqual(s["observability"], "OBSERVABILITY_OK")
        table = cli("sessions", "list", "--server", self.server.address, "--format", "text").stdout.splitlines()
        self.assertEqual(table[0].split(), ["SESSION", "FLIGHT", "STATE", "CREATED", "(UTC)", "FIRST", "EPOCH", "(UTC)",
                                            "LAST", "EPOCH", "(UTC)", "EPOCHS", "VERDICT", "OBSERVABILITY"])
        row = next(l for l in table if l.startswith(summary["session_id"]))
        self.assertEqual(row.split()[1:3], ["listed", "FINALIZED"])
        self.assertEqual(row.split()[-3:], ["7475", "OK", "OK"])
        # errors without --out: the same CSV on stdout.
        path = os.path.join(SCRATCH, "errors-to-file.csv")
        cli("errors", "--server", self.server.address, "--session", summary["session_id"], "--out", path)
        printed = cli("errors", "--server", self.server.address, "--session", summary["session_id"]).stdout
        with open(path) as f:
            self.assertEqual(printed, f.read())
        self.assertEqual(len(printed.splitlines()), 3 + 7475)  # the scale and version lines, the header


class ServerGone(unittest.TestCase):
    def test_a_stream_outliving_its_retry_window_is_taken_up_on_the_servers_return(self):
        ihdst, ins = flight("figure8")
        server = Server()
        data, port = server.data, server.port
        streaming = subprocess.Popen([STARREF, "stream", "--server", server.address, "--ihdst", ihdst, "--ins", ins,
                                      "--eop", EOP, "--rate", REPLAY_RATE, "--retry-for", "1"],
                                     stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)
        sid = json.loads(first_line(streaming))["session_id"]
        time.sleep(1)
        server.kill()
        _, err = streaming.communicate(timeout=60)
        self.assertEqual(streaming.returncode, 1, err)
        self.assertIn(f"session {sid} is kept", err)
        self.assertIn("UNAVAILABLE", err)
        server = Server(data=data, port=port)
        try:
            r = subprocess.run(printed_command(err, "resume"), capture_output=True, text=True, timeout=180)
            self.assertEqual(r.returncode, 0, r.stderr)
            offline = json.loads(cli("estimate", "--ihdst", ihdst, "--ins", ins, "--eop", EOP).stdout)
            self.assertEqual(without_ids(json.loads(r.stdout.splitlines()[-1])), offline)
        finally:
            server.stop()


class SatelliteLink(unittest.TestCase):
    """The client behind a loopback proxy that delays every byte 400 ms each way: the 800 ms round
    trip of a ground station on a satellite link. Connecting takes several round trips."""

    @classmethod
    def setUpClass(cls):
        cls.server = Server()
        cls.proxy = LoopbackProxy(("127.0.0.1", cls.server.port), one_way_delay_s=0.4)
        cls.ihdst, cls.ins = simulated("satellite-link", "--duration-s", "60", "--seed", "7")
        cls.offline = json.loads(cli("estimate", "--ihdst", cls.ihdst, "--ins", cls.ins, "--eop", EOP).stdout)

    @classmethod
    def tearDownClass(cls):
        cls.proxy.close()
        cls.server.stop()

    def run_client(self, *args):
        return subprocess.run([STARREF, *args, "--server", self.proxy.address], capture_output=True, text=True,
                              timeout=300)

    def test_health_answers_through_the_link(self):
        r = self.run_client("health")
        self.assertEqual((r.returncode, r.stdout.strip()), (0, "SERVING"), r.stderr)

    def test_submit_and_stream_give_the_offline_summary_through_the_link(self):
        for command in ("submit", "stream"):
            r = self.run_client(command, "--ihdst", self.ihdst, "--ins", self.ins, "--eop", EOP, "--flight-id", command)
            self.assertEqual(r.returncode, 0, f"{command}: {r.stderr}")
            self.assertEqual(without_ids(json.loads(r.stdout.splitlines()[-1])), self.offline, command)

    def test_a_connect_timeout_shorter_than_the_handshake_fails(self):
        # The server's first HTTP/2 frame arrives 800 ms after the connection opens: 0.3 s is too short,
        # which shows that the option reaches gRPC (and that 20 s, the default, is what lets the rest pass).
        r = self.run_client("health", "--connect-timeout-s", "0.3")
        self.assertEqual(r.returncode, 1, r.stdout + r.stderr)
        self.assertIn("UNAVAILABLE", r.stdout + r.stderr)


if __name__ == "__main__":
    harness.main()
