"""Never confidently wrong: the common mistakes, reproduced with `starref simulate`, through the real
`starref` binary (offline, and through the real server for the service's verdict, live and final).

  verdict_test.py BUILD_DIR SOURCE_DIR SCRATCH_DIR

Each trap must print its summary, be not VERDICT_OK, exit 3 and give a reason that names the real
cause; clean flights must be VERDICT_OK, exit 0, with chi2/dof within [0.8, 1.25]; offsets of
±0.5 s must be found to 0.5 ms with --estimate-time-offset. The reference flights are
tests/data/flights (see tests/data/README.md).
"""
import json
import os
import subprocess
import unittest

import harness
from harness import EOP, SCRATCH, STARREF, OneServer, flight, pb, read_batches, stream
import grpc  # noqa: E402,F401

AXES = ("roll", "pitch", "yaw")


def simulate(name, *args):
    out = os.path.join(SCRATCH, "sim", name)
    subprocess.run([STARREF, "simulate", "--out", out, "--eop", EOP, *args], check=True, capture_output=True)
    with open(os.path.join(out, "truth.json")) as f:
        return os.path.join(out, "ihdst.csv"), os.path.join(out, "ins.csv"), json.load(f)


def run(*args):
    r = subprocess.run([STARREF, *args], capture_output=True, text=True, timeout=300)
    lines = [line for line in r.stdout.splitlines() if line.strip()]
    return r.returncode, (json.loads(lines[-1]) if lines else None), r.stderr


def without_declaration(path):
    """The file as another tool would write it: no '# time_scale:' line."""
    out = path + ".undeclared.csv"
    with open(path) as src, open(out, "w") as dst:
        dst.writelines(line for line in src if not line.startswith("# time_scale:"))
    return out


def edit_column(path, column, change, name):
    out = os.path.join(os.path.dirname(path), name)
    with open(path) as src, open(out, "w") as dst:
        header = None
        for line in src:
            if line.startswith("#") or header is None:
                if not line.startswith("#"):
                    header = line.strip().split(",")
                dst.write(line)
                continue
            f = line.strip().split(",")
            i = header.index(column)
            f[i] = repr(change(float(f[i])))
            dst.write(",".join(f) + "\n")
    return out


class Traps(unittest.TestCase):
    def assertTrap(self, args, cause, verdict="VERDICT_SUSPECT"):
        code, s, err = run("estimate", *args)
        self.assertIsNotNone(s, err)  # the summary is printed all the same
        self.assertEqual(code, 3, err)
        if verdict:
            self.assertEqual(s["verdict"], verdict, s["verdict_reasons"])
        else:
            self.assertNotEqual(s["verdict"], "VERDICT_OK")
        self.assertTrue(any(cause in r for r in s["verdict_reasons"]), (cause, s["verdict_reasons"]))
        self.assertIn(s["verdict"], err)  # and said on stderr, with the reasons
        return s

    def test_posix_utc_stamps_read_as_gps(self):
        ihdst, ins, _ = simulate("utc", "--seed", "31", "--time-scale", "utc")
        s = self.assertTrap(["--ihdst", without_declaration(ihdst), "--ins", without_declaration(ins), "--eop", EOP],
                            "read as UTC (POSIX) they fall on 2019-08-20, inside the Earth orientation table: check "
                            "--time-scale")
        self.assertTrue(any(r.startswith("misalignment: ") for r in s["verdict_reasons"]))
        # The per-epoch Earth orientation warning is one line with its count.
        eop_warnings = [w for w in s["warnings"] if "outside the Earth orientation table" in w]
        self.assertEqual(len(eop_warnings), 1, s["warnings"])
        self.assertIn(f"({s['epochs']['paired']} times, from 2029-08-2", eop_warnings[0])
        self.assertEqual(s["time_scale"], "TIME_SCALE_GPS")
        self.assertTrue(s["first_epoch_utc"].startswith("2029-08-2"))

    def test_an_ins_clock_late_without_estimating_it(self):
        for tau in ("0.2", "0.5"):
            with self.subTest(tau=tau):
                ihdst, ins, _ = simulate(f"late{tau}", "--seed", "32", "--ins-time-offset-s", tau)
                # So far off that the motion no longer separates X and Y either: any verdict but OK.
                s = self.assertTrap(["--ihdst", ihdst, "--ins", ins, "--eop", EOP],
                                    f"the INS clock appears {float(tau):.3f} s behind the tracker's", verdict=None)
                self.assertIn("rerun with --estimate-time-offset", s["verdict_reasons"][0])

    def test_a_tracker_or_an_ins_noisier_than_declared(self):
        for name, sim in (("tracker10x", ["--ihdst-noise-arcsec", "10,100"]), ("ins10x", ["--ins-noise-deg", "0.1,0.1,0.1"])):
            with self.subTest(name):
                ihdst, ins, _ = simulate(name, "--seed", "33", *sim)
                # The diagnosis names a noise level under which the whole flight passes, first; which
                # sensor is the noisier the fit tells apart only as far as their noise differs in
                # shape, so for the tracker an INS level that passes is an answer too.
                s = self.assertTrap(["--ihdst", ihdst, "--ins", ins, "--eop", EOP], "noise is ")
                top = s["diagnoses"][0]
                self.assertEqual(top["cause"], "DIAGNOSIS_CAUSE_INS_NOISE")
                self.assertTrue(top["explains"], top)
                self.assertIn("rerun with " + top["fix"], s["verdict_reasons"][0])
                if name == "ins10x":
                    self.assertTrue(top["fix"].startswith("--ins-noise-deg 0.1"), top["fix"])

    def test_an_ins_position_ten_degrees_off(self):
        ihdst, ins, _ = simulate("pos", "--seed", "34")
        off = edit_column(ins, "lat_deg", lambda v: v + 10, "ins-lat10.csv")
        self.assertTrap(["--ihdst", ihdst, "--ins", off, "--eop", EOP], "the INS position")

    def test_no_earth_orientation(self):
        ihdst, ins, _ = simulate("noeop", "--seed", "35")
        self.assertTrap(["--ihdst", ihdst, "--ins", ins], "Earth orientation: none given")

    def test_a_four_epoch_file(self):
        ihdst, ins, _ = simulate("four", "--seed", "36")
        with open(ihdst) as f:
            lines = f.readlines()
        body = [line for line in lines if not line.startswith("#")]
        four = os.path.join(os.path.dirname(ihdst), "four.csv")
        with open(four, "w") as f:
            f.writelines([body[0]] + [body[1 + 1500 * k] for k in range(4)])
        self.assertTrap(["--ihdst", four, "--ins", ins, "--eop", EOP, "--outlier-sigma", "0"],
                        "epochs: 4 paired, fewer than --min-epochs 100")


class CleanFlights(unittest.TestCase):
    def assertClean(self, args):
        code, s, err = run("estimate", *args)
        self.assertEqual(code, 0, err)
        self.assertEqual(s["verdict"], "VERDICT_OK", s["verdict_reasons"])
        self.assertEqual(s["verdict_reasons"], [])
        self.assertGreaterEqual(s["fit_chi2_per_dof"], 0.8)
        self.assertLessEqual(s["fit_chi2_per_dof"], 1.25)
        return s

    def test_clean_flights_are_ok(self):
        cases = {
            "polar-2016": ["--seed", "41", "--start-position", "88.5,-30,9000", "--start-utc", "2016-12-31T23:55:00Z"],
            "antimeridian": ["--seed", "42", "--start-position", "-20,179.98,10000", "--start-utc", "2021-02-01T03:00:00Z"],
            "paper-model": ["--seed", "43", "--frame-model", "paper"],
            "ins200": ["--seed", "44", "--ins-rate-hz", "200"],
        }
        for name, sim in cases.items():
            with self.subTest(name):
                ihdst, ins, _ = simulate(name, *sim)
                extra = ["--frame-model", "paper"] if name == "paper-model" else []
                self.assertClean(["--ihdst", ihdst, "--ins", ins, "--eop", EOP, *extra])

    def test_the_reference_flights(self):
        ihdst, ins = flight("figure8")
        self.assertClean(["--ihdst", ihdst, "--ins", ins, "--eop", EOP])
        ihdst, ins = flight("yaw-only")
        code, s, _ = run("estimate", "--ihdst", ihdst, "--ins", ins, "--eop", EOP)
        self.assertEqual((code, s["verdict"]), (3, "VERDICT_NOT_OBSERVABLE"))

    def test_offsets_of_half_a_second_are_found(self):
        for tau in (0.5, -0.5):
            with self.subTest(tau=tau):
                ihdst, ins, truth = simulate(f"offset{tau}", "--seed", "45", "--ins-time-offset-s", str(tau))
                s = self.assertClean(["--ihdst", ihdst, "--ins", ins, "--eop", EOP, "--estimate-time-offset"])
                self.assertLess(abs(s["time_offset_s"] - tau), 5e-4)
                for est, sig, key in (("installation_error_deg", "installation_error_sigma_deg", "installation_error_deg"),
                                      ("misalignment_error_deg", "misalignment_error_sigma_deg", "misalignment_error_deg")):
                    for a in AXES:
                        self.assertLess(abs(s[est][a] - truth[key][a]), 3 * s[sig][a], (est, a))


class TimeScales(unittest.TestCase):
    def test_a_declared_scale_is_read_and_a_contradiction_refused(self):
        ihdst, ins, truth = simulate("declared-utc", "--seed", "51", "--time-scale", "utc")
        with open(ihdst) as f:
            self.assertIn("# time_scale: utc\n", f.read(400))
        code, s, err = run("estimate", "--ihdst", ihdst, "--ins", ins, "--eop", EOP)
        self.assertEqual((code, s["verdict"], s["time_scale"]), (0, "VERDICT_OK", "TIME_SCALE_UTC"), err)
        code, s, err = run("estimate", "--ihdst", ihdst, "--ins", ins, "--eop", EOP, "--time-scale", "gps")
        self.assertEqual(code, 1)
        self.assertIn('declares "# time_scale: utc", but --time-scale gps was given', err)

    def test_files_in_two_scales(self):
        ihdst, _, _ = simulate("two-gps", "--seed", "52")
        _, ins, _ = simulate("two-tai", "--seed", "52", "--time-scale", "tai")
        ihdst_plain, ins_plain = without_declaration(ihdst), without_declaration(ins)
        code, s, err = run("estimate", "--ihdst", ihdst_plain, "--ins", ins_plain, "--eop", EOP,
                           "--ins-time-scale", "tai")
        self.assertEqual((code, s["verdict"]), (0, "VERDICT_OK"), err)
        code, s, _ = run("estimate", "--ihdst", ihdst_plain, "--ins", ins_plain, "--eop", EOP)
        self.assertEqual(code, 1 if s is None else 3)  # 22 years apart: nothing pairs, or nothing fits


class ThroughTheServer(OneServer):
    def test_submit_exits_3_with_the_servers_verdict(self):
        ihdst, ins, _ = simulate("server-late", "--seed", "61", "--ins-time-offset-s", "0.2")
        code, s, err = run("submit", "--server", self.server.address, "--ihdst", ihdst, "--ins", ins, "--eop", EOP)
        self.assertEqual(code, 3, err)
        self.assertIn("the INS clock appears 0.200 s behind", s["verdict_reasons"][0])
        ihdst, ins, _ = simulate("server-clean", "--seed", "62")
        code, s, err = run("submit", "--server", self.server.address, "--ihdst", ihdst, "--ins", ins, "--eop", EOP)
        self.assertEqual((code, s["verdict"]), (0, "VERDICT_OK"), err)

    def live(self, ihdst, ins):
        sid = self.server.stub.CreateSession(pb.CreateSessionRequest(), timeout=10).session.session_id
        responses = stream(self.server.stub, sid, read_batches(ihdst, ins, per_batch=250))
        estimates = [r.estimate for r in responses if r.HasField("estimate")]
        self.assertGreater(len(estimates), 20)
        summary = self.server.stub.FinalizeSession(pb.FinalizeSessionRequest(session_id=sid), timeout=60).summary
        return estimates, summary

    def test_running_estimates_carry_the_verdict_live(self):
        # An INS clock 0.2 s late: suspect during the flight, not only after it.
        ihdst, ins, _ = simulate("live-late", "--seed", "63", "--ins-time-offset-s", "0.2")
        estimates, summary = self.live(ihdst, ins)
        late = estimates[len(estimates) // 2:]
        self.assertTrue(all(e.verdict != pb.VERDICT_OK for e in late))
        self.assertTrue(all(any(r.startswith(("outliers:", "fit:", "INS error model:")) for r in e.verdict_reasons)
                            for e in late),
                        late[-1].verdict_reasons)
        self.assertNotEqual(summary.verdict, pb.VERDICT_OK)
        # A clean flight: its estimates settle on OK, with the fit of the declared noise.
        ihdst, ins, _ = simulate("live-clean", "--seed", "64")
        estimates, summary = self.live(ihdst, ins)
        late = estimates[len(estimates) // 2:]
        self.assertTrue(all(e.verdict == pb.VERDICT_OK for e in late), late[-1].verdict_reasons)
        self.assertTrue(all(0.8 < e.fit_chi2_per_dof < 1.25 for e in late), [e.fit_chi2_per_dof for e in late])
        self.assertEqual((summary.verdict, list(summary.verdict_reasons)), (pb.VERDICT_OK, []))
        # The first, 10 s into the flight before the first turn, says why it is not OK yet.
        self.assertEqual(estimates[0].verdict, pb.VERDICT_NOT_OBSERVABLE)
        self.assertTrue(estimates[0].verdict_reasons[0].startswith("observability: OBSERVABILITY_"))


if __name__ == "__main__":
    harness.main()
