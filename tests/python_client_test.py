#!/usr/bin/python3
"""The Python package `starref` (client/python, as the build puts it in BUILD_DIR/python) against
the real server on 127.0.0.1: a whole flight from numpy arrays gives the offline estimate, a
watch follows a stream to its final estimate, a stream rides through a server killed and
restarted, a bad sample raises naming its index in the caller's arrays, and the columns calls
give the command line's numbers.

  python_client_test.py BUILD_DIR SOURCE_DIR SCRATCH_DIR
"""
import csv
import json
import os
import sys
import threading
import time
import unittest

import numpy as np

# The package as the build made it; before the harness, whose own stubs of starref.v1 would
# otherwise make `starref` a namespace without the package.
sys.path.insert(0, os.path.join(sys.argv[1], "python"))
import starref  # noqa: E402

import harness
from harness import EOP, SCRATCH, Server, cli, csv_rows, flight, ns  # noqa: E402

AXES = ("roll", "pitch", "yaw")
# The same samples through the service as offline: only JSON's round trip of doubles between
# them (exact in practice).
SAME_DEG = 1e-9


def arrays(ihdst_path, ins_path):
    """The two CSV files as the API's columns (numpy), as a notebook would hold them."""
    ihdst, ins = csv_rows(ihdst_path), csv_rows(ins_path)
    i = {"time_ns": np.array([ns(r["time"]) for r in ihdst], dtype=np.int64)}
    for src, dst in (("qw", "q_is_w"), ("qx", "q_is_x"), ("qy", "q_is_y"), ("qz", "q_is_z")):
        i[dst] = np.array([float(r[src]) for r in ihdst])
    n = {"time_ns": np.array([ns(r["time"]) for r in ins], dtype=np.int64)}
    for name in ("lat_deg", "lon_deg", "alt_m", "roll_deg", "pitch_deg", "yaw_deg"):
        n[name] = np.array([float(r[name]) for r in ins])
    return i, n


def keys(d, prefix=""):
    out = set()
    for k, v in d.items():
        out.add(prefix + k)
        if isinstance(v, dict):
            out |= keys(v, prefix + k + ".")
    return out


class ThePackage(unittest.TestCase):
    @classmethod
    def setUpClass(cls):
        cls.ihdst_path, cls.ins_path = flight("figure8")
        cls.ihdst, cls.ins = arrays(cls.ihdst_path, cls.ins_path)
        cls.offline = json.loads(cli("estimate", "--ihdst", cls.ihdst_path, "--ins", cls.ins_path, "--eop", EOP).stdout)

    def assertIsOffline(self, summary):
        # Exactly the keys of the command line's summary JSON (which a submit adds the ids to).
        self.assertEqual(keys(summary) - {"session_id", "flight_id"}, keys(self.offline))
        for block in ("installation_error_deg", "misalignment_error_deg", "installation_error_sigma_deg"):
            for a in AXES:
                self.assertAlmostEqual(summary[block][a], self.offline[block][a], delta=SAME_DEG)
        for a in AXES:
            self.assertAlmostEqual(summary["ame_after_deg"][a]["std"], self.offline["ame_after_deg"][a]["std"],
                                   delta=SAME_DEG)
        self.assertEqual(summary["epochs"], self.offline["epochs"])
        self.assertEqual(summary["verdict"], self.offline["verdict"])

    def test_a_flight_from_numpy_arrays_is_the_offline_estimate(self):
        server = Server()
        try:
            with starref.Client(server.address) as client:
                summary = client.submit(self.ihdst, self.ins, flight_id="numpy-1")
                self.assertIsOffline(summary)
                self.assertEqual(summary["flight_id"], "numpy-1")
                listed = [s for s in client.sessions() if s["session_id"] == summary["session_id"]]
                self.assertEqual(listed[0]["state"], "SESSION_STATE_FINALIZED")
                self.assertEqual(client.summary(summary["session_id"]), summary)

                # The per-epoch errors, as `starref errors` writes them.
                errors = client.attitude_errors(summary["session_id"])
                self.assertEqual(errors["time_ns"].dtype, np.int64)
                self.assertEqual(len(errors["time_ns"]), summary["epochs"]["paired"])
                out = os.path.join(SCRATCH, "errors.csv")
                cli("errors", "--server", server.address, "--session", summary["session_id"], "--out", out)
                rows = csv_rows(out)
                self.assertEqual(len(rows), len(errors["time_ns"]))
                for k in (0, len(rows) // 2, len(rows) - 1):
                    self.assertEqual(ns(rows[k]["time"]), errors["time_ns"][k])
                    # The CSV prints 9 decimals: half its last digit.
                    self.assertAlmostEqual(float(rows[k]["after_yaw_deg"]), errors["after_yaw_deg"][k], delta=5e-10)
                shown = client.attitude_errors(summary["session_id"], max_points=100)
                self.assertEqual(len(shown["time_ns"]), 100)
                self.assertEqual(shown["time_ns"][-1], errors["time_ns"][-1])

                client.delete(summary["session_id"])
                with self.assertRaises(starref.Error) as gone:
                    client.summary(summary["session_id"])
                self.assertEqual(gone.exception.code.name, "NOT_FOUND")
        finally:
            server.stop()

    def test_a_watch_follows_a_stream_to_the_final_estimate(self):
        server = Server()
        try:
            with starref.Client(server.address) as client:
                sid = client.create_session("watched")["session_id"]
                watched = []
                watcher = threading.Thread(target=lambda: watched.extend(starref.Client(server.address).watch(sid)))
                watcher.start()
                running = list(client.stream(sid, self.ihdst, self.ins))
                self.assertGreater(len(running), 10)
                summary = client.finalize(sid)
                watcher.join(timeout=60)
                self.assertFalse(watcher.is_alive())
                self.assertTrue(watched[-1]["final"])
                self.assertEqual(watched[-1]["installation_error_deg"], summary["installation_error_deg"])
                self.assertGreater(len([e for e in watched if not e["final"]]), 1)
                self.assertIsOffline(summary)
        finally:
            server.stop()

    def test_a_stream_rides_through_a_server_killed_and_restarted(self):
        server = Server()
        data, port = server.data, server.port
        with starref.Client(server.address, retry_for=60) as client:
            sid = client.create_session("restarted")["session_id"]
            estimates = client.stream(sid, self.ihdst, self.ins, rate=20)  # about 15 s
            seen = [next(estimates) for _ in range(3)]
            server.kill()
            time.sleep(1)
            server = Server(data=data, port=port)
            try:
                seen += list(estimates)
                summary = client.finalize(sid)
                self.assertIsOffline(summary)
                self.assertGreater(len(seen), 3)
            finally:
                server.stop()

    def test_a_bad_sample_raises_naming_its_index_in_the_arrays_given(self):
        server = Server()
        try:
            ins = {k: v.copy() for k, v in self.ins.items()}
            ins["lat_deg"][12345] = 95.0
            with starref.Client(server.address) as client:
                before = {s["session_id"] for s in client.sessions()}
                with self.assertRaises(starref.Error) as raised:
                    client.submit(self.ihdst, ins, flight_id="bad")
                self.assertEqual(raised.exception.code.name, "INVALID_ARGUMENT")
                self.assertIn("ins[12345]", raised.exception.message)
                self.assertIn("lat_deg", raised.exception.message)
                # The submit deleted the session it had made.
                self.assertEqual({s["session_id"] for s in client.sessions()}, before)
                # Refused before anything is sent: seconds as floats, an unknown column.
                floats = dict(self.ihdst, time_ns=self.ihdst["time_ns"] / 1e9)
                with self.assertRaises(starref.Error) as raised:
                    client.submit(floats, self.ins)
                self.assertIn("int64 nanoseconds", raised.exception.message)
                with self.assertRaises(starref.Error) as raised:
                    client.submit(dict(self.ihdst, qw=self.ihdst["q_is_w"]), self.ins)
                self.assertIn("unknown column 'qw'", raised.exception.message)
        finally:
            server.stop()

    def test_convert_reference_is_the_command_lines_convert(self):
        server = Server()
        try:
            path = os.path.join(SCRATCH, "convert-in.csv")
            rows = csv_rows(self.ins_path)[:500:10]
            with open(path, "w", newline="") as f:
                w = csv.writer(f)
                w.writerow(["time", "lat_deg", "lon_deg", "alt_m"])
                for r in rows:
                    w.writerow([r["time"], r["lat_deg"], r["lon_deg"], r["alt_m"]])
            out = os.path.join(SCRATCH, "convert-out.csv")
            cli("convert", "--in", path, "--out", out, "--eop", EOP)
            expected = csv_rows(out)
            with starref.Client(server.address) as client:
                got = client.convert_reference(np.array([ns(r["time"]) for r in rows], dtype=np.int64),
                                               [float(r["lat_deg"]) for r in rows], [float(r["lon_deg"]) for r in rows],
                                               [float(r["alt_m"]) for r in rows])
            self.assertEqual(len(got["q_ni_w"]), len(expected))
            for k, r in enumerate(expected):
                for c in ("w", "x", "y", "z"):
                    self.assertEqual(got["q_ni_" + c][k], float(r["ni_q" + c]))  # the same code, the same doubles
        finally:
            server.stop()


if __name__ == "__main__":
    harness.main()
