"""A team's first-flight mistakes, written into a simulated flight's files as a logger would, and
`starref estimate` (the real binary) on each: the verdict is not OK, the first diagnosis names the
mistake, explains the data over the whole flight and gives the fix, and the fix gives VERDICT_OK
with X and Y within 3 sigma of truth.json. The clean flight is the control: no diagnosis.

Data: `starref simulate --seed 29` (600 s, 25 Hz tracker, 100 Hz INS), written into the scratch
folder by this test; each mistake is a transform of those files below.
"""
import json
import math
import os

import harness
from harness import SCRATCH, cli

MISTAKES = os.path.join(SCRATCH, "mistakes")


def read(path):
    with open(path) as f:
        lines = f.readlines()
    first = next(i for i, line in enumerate(lines) if line.startswith("time,"))
    return lines[:first + 1], [line.rstrip("\n").split(",") for line in lines[first + 1:]]


def write(name, head, rows):
    os.makedirs(MISTAKES, exist_ok=True)
    path = os.path.join(MISTAKES, name)
    with open(path, "w") as f:
        f.writelines(head)
        f.writelines(",".join(r) + "\n" for r in rows)
    return path


def negated(v):
    return v[1:] if v.startswith("-") else "-" + v


def summary(*args, exit_code=None):
    r = cli("estimate", "--eop", harness.EOP, *args, check=False)
    assert r.returncode in (0, 3), r.stderr
    if exit_code is not None:
        assert r.returncode == exit_code, (r.returncode, r.stderr)
    return json.loads(r.stdout)


class Mistakes(harness.unittest.TestCase):
    @classmethod
    def setUpClass(cls):
        cls.ihdst, cls.ins = harness.simulated("diagnosis", "--duration-s", "600", "--seed", "29")
        with open(os.path.join(os.path.dirname(cls.ihdst), "truth.json")) as f:
            cls.truth = json.load(f)

    def assertMatchesTruth(self, s, sigmas=3):
        for est, sig, true in (("installation_error_deg", "installation_error_sigma_deg", "installation_error_deg"),
                               ("misalignment_error_deg", "misalignment_error_sigma_deg", "misalignment_error_deg")):
            for axis in ("roll", "pitch", "yaw"):
                err = abs(s[est][axis] - self.truth[true][axis])
                self.assertLess(err, sigmas * s[sig][axis], f"{est}.{axis}: {s[est][axis]} vs {self.truth[true][axis]}")

    def assertDiagnosed(self, cause, fix, *files):
        s = summary(*files, exit_code=3)
        self.assertNotEqual(s["verdict"], "VERDICT_OK")
        top = s["diagnoses"][0]
        self.assertEqual(top["cause"], "DIAGNOSIS_CAUSE_" + cause, s["diagnoses"])
        self.assertTrue(top["explains"])
        self.assertTrue(top["whole_flight"])
        self.assertEqual(top["fix"], fix)
        self.assertLess(top["chi2_per_dof"], 1.2)
        # The first reason names it and the fix.
        self.assertTrue(s["verdict_reasons"][0].endswith("rerun with " + fix), s["verdict_reasons"][0])
        fixed = summary(*files, *fix.split(), exit_code=0)
        self.assertEqual(fixed["verdict"], "VERDICT_OK", fixed["verdict_reasons"])
        self.assertEqual(fixed["diagnoses"], [])
        return fixed

    def test_clean_flight_has_no_diagnosis(self):
        s = summary("--ihdst", self.ihdst, "--ins", self.ins, exit_code=0)
        self.assertEqual(s["diagnoses"], [])
        self.assertEqual(s["rejected_segments"], [])
        self.assertMatchesTruth(s)

    def test_tracker_quaternions_written_as_q_si(self):
        head, rows = read(self.ihdst)
        bad = write("q_si.csv", head, [[t, w, negated(x), negated(y), negated(z)] for t, w, x, y, z in rows])
        fixed = self.assertDiagnosed("TRACKER_QUATERNION_FRAME", "--ihdst-quaternion-frame q_si",
                                     "--ihdst", bad, "--ins", self.ins)
        # The summary records how the files were read: this one option, the rest the defaults.
        self.assertEqual({k: v for k, v in fixed["input_conventions"].items() if v}, {"ihdst_quaternion_frame": "q_si"})
        self.assertMatchesTruth(fixed)

    def test_tracker_quaternions_written_scalar_last(self):
        head, rows = read(self.ihdst)
        bad = write("xyzw.csv", head, [[t, x, y, z, w] for t, w, x, y, z in rows])
        self.assertMatchesTruth(self.assertDiagnosed("TRACKER_QUATERNION_ORDER", "--ihdst-quaternion-order xyzw",
                                                     "--ihdst", bad, "--ins", self.ins))

    def test_jpl_quaternions(self):
        head, rows = read(self.ihdst)
        bad = write("jpl.csv", head, [[t, negated(x), negated(y), negated(z), w] for t, w, x, y, z in rows])
        self.assertMatchesTruth(self.assertDiagnosed(
            "TRACKER_JPL_QUATERNION", "--ihdst-quaternion-frame q_si --ihdst-quaternion-order xyzw",
            "--ihdst", bad, "--ins", self.ins))

    def test_ins_heading_written_as_enu_yaw(self):
        head, rows = read(self.ins)
        bad = write("enu.csv", head, [[r[0], r[1], r[2], "%.10f" % (90 - float(r[3])), *r[4:]] for r in rows])
        self.assertMatchesTruth(self.assertDiagnosed("INS_HEADING", "--ins-heading enu",
                                                     "--ihdst", self.ihdst, "--ins", bad))

    def test_ins_angles_in_radians(self):
        head, rows = read(self.ins)
        bad = write("rad.csv", head, [[r[0], *("%.12f" % math.radians(float(v)) for v in r[1:4]), *r[4:]]
                                      for r in rows])
        self.assertMatchesTruth(self.assertDiagnosed("INS_ANGLE_UNIT", "--ins-angle-unit rad",
                                                     "--ihdst", self.ihdst, "--ins", bad))

    def test_gps_times_labelled_utc(self):
        # The INS file's times are GPS calendar times written as POSIX seconds and labelled UTC:
        # 18 s late against the tracker at the flight's date (2019).
        head, rows = read(self.ins)
        head = [h.replace("time_scale: gps", "time_scale: utc") for h in head]
        bad = write("gps_as_utc.csv", head, [["%.9f" % (float(r[0]) + 315964800), *r[1:]] for r in rows])
        s = summary("--ihdst", self.ihdst, "--ins", bad, exit_code=3)
        top = s["diagnoses"][0]
        self.assertEqual(top["cause"], "DIAGNOSIS_CAUSE_TIME_SCALE")
        self.assertTrue(top["explains"])
        self.assertIn("18.000 s apart", top["description"])
        self.assertIn("the INS file's GPS times read as UTC", top["description"])
        self.assertEqual(top["fix"], "--time-offset-s -18")
        fixed = summary("--ihdst", self.ihdst, "--ins", bad, "--time-offset-s", "-18", exit_code=0)
        self.assertMatchesTruth(fixed)

    def test_an_ins_clock_running_300_ppm_fast(self):
        # The INS logger's clock gains 300 us a second: 0.18 s over the flight.
        head, rows = read(self.ins)
        t0 = float(rows[0][0])
        bad = write("drift.csv", head, [["%.9f" % (t0 + (float(r[0]) - t0) * (1 + 300e-6)), *r[1:]] for r in rows])
        fixed = self.assertDiagnosed("CLOCK_DRIFT", "--estimate-time-offset --estimate-clock-drift",
                                     "--ihdst", self.ihdst, "--ins", bad)
        # tau falls by 300 us a second: the INS sample stamped t is the instant t + tau(t).
        self.assertAlmostEqual(fixed["clock_drift_ppm"], -300, delta=5)
        self.assertLess(fixed["clock_drift_sigma_ppm"], 5)
        self.assertAlmostEqual(fixed["time_offset_s"], -300e-6 * 300, delta=1e-3)  # at the middle, 300 s in
        self.assertMatchesTruth(fixed)

    def test_no_drift_is_found_on_a_clean_flight(self):
        s = summary("--ihdst", self.ihdst, "--ins", self.ins, "--estimate-time-offset", "--estimate-clock-drift",
                    exit_code=0)
        self.assertLess(abs(s["clock_drift_ppm"]), 3 * s["clock_drift_sigma_ppm"])
        self.assertMatchesTruth(s)

    def test_frozen_ins_is_left_out_and_the_flight_is_ok(self):
        # The logger repeats its last row for 40 s from t = 300 s (6.7% of the flight).
        head, rows = read(self.ins)
        t0 = float(rows[0][0])
        frozen, out = None, []
        for r in rows:
            if 300 <= float(r[0]) - t0 < 340:
                frozen = frozen or r[1:]
                r = [r[0], *frozen]
            out.append(r)
        bad = write("frozen.csv", head, out)
        s = summary("--ihdst", self.ihdst, "--ins", bad, exit_code=0)
        self.assertEqual(s["verdict"], "VERDICT_OK", s["verdict_reasons"])
        [segment] = s["rejected_segments"]
        self.assertEqual(segment["cause"], "DIAGNOSIS_CAUSE_FROZEN_INS")
        self.assertEqual(segment["samples"], 4000)
        self.assertEqual(segment["epochs"], 1000)  # 25 Hz over the 40 s
        self.assertTrue(any("repeated its last sample" in w for w in s["warnings"]), s["warnings"])
        self.assertMatchesTruth(s)

    def test_a_tracker_holding_a_wrong_attitude_for_30_percent_of_the_flight(self):
        # From 200 s to 380 s the tracker's attitude is 0.5 deg off about its x axis (a star field
        # misidentified): 30% of the epochs in one block. X and Y come from the rest.
        head, rows = read(self.ihdst)
        t0 = float(rows[0][0])
        h = math.radians(0.5) / 2
        dw, dx = math.cos(h), math.sin(h)
        out = []
        for t, w, x, y, z in rows:
            if 200 <= float(t) - t0 < 380:
                w, x, y, z = (float(v) for v in (w, x, y, z))
                # q ⊗ (cos h, sin h, 0, 0)
                w, x, y, z = (w * dw - x * dx, w * dx + x * dw, y * dw + z * dx, z * dw - y * dx)
                w, x, y, z = ("%.15f" % v for v in (w, x, y, z))
            out.append([t, w, x, y, z])
        bad = write("held.csv", head, out)
        s = summary("--ihdst", bad, "--ins", self.ins, exit_code=3)
        self.assertMatchesTruth(s)
        self.assertAlmostEqual(s["epochs"]["outliers"] / s["epochs"]["paired"], 0.3, delta=0.01)
        runs = [g for g in s["rejected_segments"] if g["cause"] == "DIAGNOSIS_CAUSE_OUTLIER_RUN"]
        self.assertEqual(len(runs), 1, s["rejected_segments"])
        self.assertGreaterEqual(runs[0]["epochs"], 4400)
        self.assertTrue(runs[0]["start_utc"].startswith("2019-08-20T20:03:20"), runs[0])

    def test_forty_percent_random_outliers(self):
        ihdst, ins = harness.simulated("outliers40", "--duration-s", "600", "--seed", "30", "--outlier-fraction", "0.4",
                                       "--outlier-deg", "0.3")
        with open(os.path.join(os.path.dirname(ihdst), "truth.json")) as f:
            truth = json.load(f)
        s = summary("--ihdst", ihdst, "--ins", ins, exit_code=3)
        self.assertAlmostEqual(s["epochs"]["outliers"] / s["epochs"]["paired"], 0.4, delta=0.02)
        saved, self.truth = self.truth, truth
        try:
            self.assertMatchesTruth(s)
        finally:
            self.truth = saved

    def test_a_misfit_nothing_explains_says_so(self):
        # Every tracker attitude turned by a random rotation: no reading fits it.
        import random
        rng = random.Random(29)
        print(f"random seed 29")
        head, rows = read(self.ihdst)
        out = []
        for t, w, x, y, z in rows:
            a = [rng.gauss(0, 1) for _ in range(4)]
            n = math.sqrt(sum(v * v for v in a))
            out.append([t, *("%.12f" % (v / n) for v in a)])
        bad = write("noise.csv", head, out)
        s = summary("--ihdst", bad, "--ins", self.ins, exit_code=3)
        self.assertFalse(any(d["explains"] for d in s["diagnoses"]))
        self.assertEqual(s["diagnoses"][-1]["cause"], "DIAGNOSIS_CAUSE_UNEXPLAINED")
        self.assertTrue(s["verdict_reasons"][-1].startswith("none of the usual mistakes explains the misfit: tried "))
        self.assertFalse(any(d["fix"] for d in s["diagnoses"]))


if __name__ == "__main__":
    harness.main()
