#!/usr/bin/python3
"""End-to-end tests of `starref estimate` and `starref simulate` (design §9), run by ctest with
Debian's /usr/bin/python3 (standard library only).

  estimate_cli_test.py STARREF_BINARY TEST_DATA_DIR SCRATCH_DIR
"""
import csv
import gzip
import json
import math
import os
import re
import shutil
import subprocess
import sys
import unittest

BINARY, DATA, SCRATCH = sys.argv[1:4]
EOP = os.path.join(DATA, "eop", "eopc04_IAU2000.2015-2022")
AXES = ("roll", "pitch", "yaw")


def run(*args):
    return subprocess.run([BINARY, *args], capture_output=True, text=True, timeout=300)


def estimate(*args, exit_code=0):
    """The summary; exit 0 means VERDICT_OK, 3 any other verdict (the summary is printed either way)."""
    r = run("estimate", *args)
    if r.returncode != exit_code:
        raise AssertionError(f"estimate exited {r.returncode}, not {exit_code}: {r.stderr}")
    lines = r.stdout.strip().splitlines()
    assert len(lines) == 1, r.stdout
    return json.loads(lines[0])


def reference_flight(name):
    """Decompresses tests/data/flights/NAME (copied from shared/reference/flights) once."""
    out = os.path.join(SCRATCH, "flights", name)
    if not os.path.exists(os.path.join(out, "ins.csv")):
        os.makedirs(out, exist_ok=True)
        for f in ("ihdst.csv", "ins.csv"):
            with gzip.open(os.path.join(DATA, "flights", name, f + ".gz"), "rb") as src, \
                    open(os.path.join(out, f), "wb") as dst:
                shutil.copyfileobj(src, dst)
    with open(os.path.join(DATA, "flights", name, "truth.json")) as f:
        return out, json.load(f)


class ReferenceFlights(unittest.TestCase):
    def check_figure8(self, method):
        d, truth = reference_flight("figure8")
        s = estimate("--ihdst", f"{d}/ihdst.csv", "--ins", f"{d}/ins.csv", "--eop", EOP, "--method", method)
        self.assertEqual(s["observability"], "OBSERVABILITY_OK")
        self.assertEqual(s["epochs"]["paired"], truth["st_epochs"])
        self.assertEqual(s["frame_model"], "FRAME_MODEL_IAU2006")
        for est, sig, key, crlb in (("installation_error_deg", "installation_error_sigma_deg",
                                     "installation_error_deg", "crlb_installation_deg"),
                                    ("misalignment_error_deg", "misalignment_error_sigma_deg",
                                     "misalignment_error_deg", "crlb_misalignment_deg")):
            for a in AXES:
                err = s[est][a] - truth[key][a]
                bound = truth[crlb][a]
                with self.subTest(method=method, angle=f"{est}.{a}"):
                    self.assertLess(abs(err), 4 * bound, f"error {err:.3g} deg, CRLB {bound:.3g}")
                    self.assertGreaterEqual(s[sig][a], 0.67 * bound)
                    self.assertLessEqual(s[sig][a], 1.5 * bound)
        # After compensation the AME standard deviation is about 0.0076 deg per axis, mean near 0.
        for a in AXES:
            after = s["ame_after_deg"][a]
            self.assertAlmostEqual(after["std"], 0.0076, delta=0.0006)
            self.assertLess(abs(after["mean"]), 0.0005)
            self.assertEqual(after["count"], truth["st_epochs"])
            self.assertGreater(s["ame_before_deg"][a]["rms"], 10 * after["rms"])
        return s

    def test_figure8_mle_reproduces_the_truth_within_four_crlb(self):
        self.check_figure8("mle")

    def test_figure8_cls_reproduces_the_truth_within_four_crlb(self):
        self.check_figure8("cls")

    def test_yaw_only_is_not_ok_and_its_yaw_is_not_confident(self):
        d, _ = reference_flight("yaw-only")
        s = estimate("--ihdst", f"{d}/ihdst.csv", "--ins", f"{d}/ins.csv", "--eop", EOP, exit_code=3)
        self.assertNotEqual(s["observability"], "OBSERVABILITY_OK")
        self.assertEqual(s["verdict"], "VERDICT_NOT_OBSERVABLE")
        self.assertGreater(s["installation_error_sigma_deg"]["yaw"], 0.1)
        self.assertTrue(any(r.startswith("observability: OBSERVABILITY_") and "rotate about more than one axis" in r
                            for r in s["verdict_reasons"]), s["verdict_reasons"])

    def test_errors_out_has_one_row_per_paired_epoch(self):
        d, truth = reference_flight("figure8")
        path = os.path.join(SCRATCH, "figure8-errors.csv")
        s = estimate("--ihdst", f"{d}/ihdst.csv", "--ins", f"{d}/ins.csv", "--eop", EOP, "--errors-out", path)
        with open(path) as f:
            self.assertEqual(f.readline(), "# time_scale: gps\n")  # the scale of its times
            self.assertTrue(f.readline().startswith("# written_by: starref "))  # and what wrote it
            rows = list(csv.DictReader(f))
        self.assertEqual(len(rows), s["epochs"]["paired"])
        after = [float(r["after_roll_deg"]) for r in rows if r["outlier"] == "0"]
        mean = sum(after) / len(after)
        std = math.sqrt(sum((v - mean) ** 2 for v in after) / (len(after) - 1))
        self.assertAlmostEqual(std, s["ame_after_deg"]["roll"]["std"], delta=1e-8)
        self.assertEqual(rows[0]["time"], "1250366418.503100000")
        # The rotation vector and the Euler difference agree to first order at these small angles.
        r0 = rows[100]
        self.assertAlmostEqual(float(r0["after_rx_deg"]), float(r0["after_roll_deg"]), delta=2e-3)


class SimulatedFlights(unittest.TestCase):
    def simulate(self, name, *args):
        out = os.path.join(SCRATCH, "sim", name)
        r = run("simulate", "--out", out, "--eop", EOP, *args)
        self.assertEqual(r.returncode, 0, r.stderr)
        with open(os.path.join(out, "truth.json")) as f:
            return out, json.load(f)

    def test_time_offset_and_outliers_with_random_signs_and_quaternion_ins(self):
        d, truth = self.simulate("offset", "--seed", "7", "--ins-time-offset-s", "0.010", "--outlier-fraction",
                                 "0.02", "--ins-quaternion", "--ins-rate-hz", "200")
        s = estimate("--ihdst", f"{d}/ihdst.csv", "--ins", f"{d}/ins.csv", "--eop", EOP, "--estimate-time-offset")
        self.assertLess(abs(s["time_offset_s"] - 0.010), 2e-4)
        self.assertGreater(s["time_offset_sigma_s"], 0)
        self.assertGreaterEqual(s["epochs"]["outliers"], 0.95 * truth["st_outliers"])
        self.assertLessEqual(s["epochs"]["outliers"], truth["st_outliers"] + 0.005 * truth["st_epochs"])
        for est, sig, key in (("installation_error_deg", "installation_error_sigma_deg", "installation_error_deg"),
                              ("misalignment_error_deg", "misalignment_error_sigma_deg", "misalignment_error_deg")):
            for a in AXES:
                with self.subTest(angle=f"{est}.{a}"):
                    self.assertLess(abs(s[est][a] - truth[key][a]), 4 * s[sig][a])

    def test_the_papers_experiment_at_noise_factor_five(self):
        d, truth = self.simulate("paper5", "--seed", "3", "--paper-noise", "5")
        self.assertEqual(truth["st_noise_arcsec"], [25.0, 25.0])
        s = estimate("--ihdst", f"{d}/ihdst.csv", "--ins", f"{d}/ins.csv", "--eop", EOP,
                     "--ihdst-noise-arcsec", "25,25", "--ins-noise-deg", "0.05,0.05,0.05")
        for key in ("installation_error_deg", "misalignment_error_deg"):
            for a in AXES:
                self.assertLess(abs(s[key][a] - truth[key][a]), 2e-3)  # the paper's claim, one run

    def test_a_navigation_grade_ins_is_assessed_not_rejected(self):
        # Half an hour of an INS that errs like a real one: white 0.002 deg on its angles, and a
        # navigation-frame misalignment of Gauss-Markov 0.01 deg at 600 s with a Schuler oscillation
        # of 0.008 deg in the tilt; declared, as a datasheet would, by its white level only.
        d, truth = self.simulate("nav-grade", "--seed", "12", "--duration-s", "1800",
                                 "--ins-noise-deg", "0.002,0.002,0.002",
                                 "--ins-error-model", "gm:0.01/600,schuler:0.008")
        self.assertEqual(truth["ins_error_model"], "gm:0.01/600,schuler:0.008")
        flags = ("--ihdst", f"{d}/ihdst.csv", "--ins", f"{d}/ins.csv", "--eop", EOP,
                 "--ins-noise-deg", "0.002,0.002,0.002")
        s = estimate(*flags)
        self.assertEqual(s["verdict"], "VERDICT_OK", s["verdict_reasons"])
        self.assertLessEqual(s["epochs"]["outliers"], 0.01 * s["epochs"]["paired"])
        for a in AXES:
            with self.subTest(angle=a):
                sigma = s["installation_error_sigma_deg"][a]
                self.assertLess(abs(s["installation_error_deg"][a] - truth["installation_error_deg"][a]), 4 * sigma)
                self.assertLess(sigma * 3600, 5)
        ins_error = s["ins_error"]
        self.assertEqual(ins_error["model_requested"], "auto")
        self.assertTrue(ins_error["model_used"].startswith("gm:"), ins_error["model_used"])
        # The white level from the fast residuals; the process's own motion within a second adds a
        # few per cent to them (measured 6%).
        for a in AXES:
            self.assertAlmostEqual(ins_error["white_noise_deg"][a] / 0.002, 1, delta=0.1)
        # The INS's own error is reported: its spread per navigation axis is the drawn slow error's
        # about its mean (truth.json), with the white noise and the tracker's on top.
        for axis in ins_error["navigation_axes"]:
            drawn = truth["ins_slow_error_deg"]["std"][axis["axis"]]
            with self.subTest(axis=axis["axis"]):
                self.assertGreater(axis["std_deg"], 0.95 * drawn)
                self.assertLess(axis["std_deg"], math.hypot(drawn, 0.004))
        self.assertGreater(len(ins_error["allan_deviation"]["tau_s"]), 10)
        # Taken as white noise, the same data lose their INS's error as outliers.
        white = estimate(*flags, "--ins-error-model", "none", exit_code=3)
        self.assertEqual(white["verdict"], "VERDICT_SUSPECT")
        self.assertGreater(white["epochs"]["outliers"], 0.2 * white["epochs"]["paired"])

    def test_without_estimating_the_offset_the_estimates_are_biased(self):
        d, truth = self.simulate("bias", "--seed", "8", "--ins-time-offset-s", "0.010")
        s = estimate("--ihdst", f"{d}/ihdst.csv", "--ins", f"{d}/ins.csv", "--eop", EOP, exit_code=3)
        self.assertEqual(s["verdict"], "VERDICT_SUSPECT")
        self.assertIn("the INS clock appears 0.010 s behind", s["verdict_reasons"][0])
        worst = max(abs(s["installation_error_deg"][a] - truth["installation_error_deg"][a]) /
                    s["installation_error_sigma_deg"][a] for a in AXES)
        # The fitted INS error model takes part of the offset's error as a fast "slow error" (its
        # correlation time at the bound, a reason of its own) and widens sigma: still beyond 3 sigma.
        self.assertGreater(worst, 3)
        white = estimate("--ihdst", f"{d}/ihdst.csv", "--ins", f"{d}/ins.csv", "--eop", EOP,
                         "--ins-error-model", "none", exit_code=3)
        self.assertIn("the INS clock appears 0.010 s behind", white["verdict_reasons"][0])
        worst = max(abs(white["installation_error_deg"][a] - truth["installation_error_deg"][a]) /
                    white["installation_error_sigma_deg"][a] for a in AXES)
        self.assertGreater(worst, 10)

    def test_paper_frame_model_and_utc_time(self):
        d, truth = self.simulate("paper", "--seed", "9", "--frame-model", "paper", "--time-scale", "utc")
        s = estimate("--ihdst", f"{d}/ihdst.csv", "--ins", f"{d}/ins.csv", "--eop", EOP,
                     "--frame-model", "paper", "--time-scale", "utc")
        self.assertEqual(s["frame_model"], "FRAME_MODEL_PAPER")
        for a in AXES:
            self.assertLess(abs(s["installation_error_deg"][a] - truth["installation_error_deg"][a]),
                            4 * s["installation_error_sigma_deg"][a])


class FilesFromOtherTools(unittest.TestCase):
    """A simulated flight rewritten as spreadsheets and other loggers write CSV: a UTF-8 byte
    order mark before a comment, capitalised and quoted headers, ';' or tab separators, quaternions
    printed to 5 decimals (norms up to ~1e-5 from 1, past the API's 1e-6). The estimate must be the
    one of the original files within a fraction of its σ: 5-decimal rounding adds ~2e-6 rad per
    component, far below the IHDST's 1–10″ (5e-6–5e-5 rad) noise."""

    def test_a_spreadsheet_export_gives_the_estimate_of_the_original_files(self):
        d = os.path.join(SCRATCH, "sim", "spreadsheet")
        r = run("simulate", "--out", d, "--eop", EOP, "--seed", "5", "--duration-s", "200", "--ins-quaternion")
        self.assertEqual(r.returncode, 0, r.stderr)
        original = estimate("--ihdst", f"{d}/ihdst.csv", "--ins", f"{d}/ins.csv", "--eop", EOP)
        worst_norm_deviation = 0
        for name, separator in (("ihdst", ";"), ("ins", "\t")):
            with open(f"{d}/{name}.csv") as f:
                rows = [line.rstrip("\n").split(",") for line in f if not line.startswith("#")]
            header, rows = rows[0], rows[1:]
            q_columns = [header.index(c) for c in ("qw", "qx", "qy", "qz")]
            with open(f"{d}/{name}-export.csv", "w", encoding="utf-8-sig", newline="") as f:
                f.write("# time_scale: gps\r\n")
                f.write(separator.join(f'"{h.upper()}"' for h in header) + "\r\n")
                for row in rows:
                    for c in q_columns:
                        row[c] = f"{float(row[c]):.5f}"
                    q = [float(row[c]) for c in q_columns]
                    worst_norm_deviation = max(worst_norm_deviation, abs(math.sqrt(sum(v * v for v in q)) - 1))
                    f.write(separator.join(row) + "\r\n")
        self.assertGreater(worst_norm_deviation, 1e-6)  # the rule by decimals is what admits them
        exported = estimate("--ihdst", f"{d}/ihdst-export.csv", "--ins", f"{d}/ins-export.csv", "--eop", EOP)
        self.assertEqual(exported["epochs"]["paired"], original["epochs"]["paired"])
        for est, sig in (("installation_error_deg", "installation_error_sigma_deg"),
                         ("misalignment_error_deg", "misalignment_error_sigma_deg")):
            for a in AXES:
                with self.subTest(angle=f"{est}.{a}"):
                    self.assertLess(abs(exported[est][a] - original[est][a]), 0.25 * original[sig][a])

        # The same file with a fixed tolerance tighter than its printing: refused, saying how to set it.
        r = run("estimate", "--ihdst", f"{d}/ihdst-export.csv", "--ins", f"{d}/ins-export.csv", "--eop", EOP,
                "--quaternion-norm-tolerance", "1e-6")
        self.assertEqual(r.returncode, 1, r.stderr)
        self.assertRegex(r.stderr, r"ihdst-export.csv:\d+:2 \(qw\): q_is norm = [0-9.]+; must be within 1e-06 of 1 "
                                   r"\(--quaternion-norm-tolerance\)")


class BadInput(unittest.TestCase):
    def setUp(self):
        self.dir = os.path.join(SCRATCH, "bad", self.id().split(".")[-1])
        os.makedirs(self.dir, exist_ok=True)
        self.ins = os.path.join(self.dir, "ins.csv")
        with open(self.ins, "w") as f:
            f.write("time,roll_deg,pitch_deg,yaw_deg,lat_deg,lon_deg,alt_m\n")
            for k in range(0, 101):
                f.write(f"{1000 + k * 0.01:.2f},1,2,{3 + k * 0.1},34,108,1000\n")

    def fails(self, ihdst_text, expected, ins=None):
        path = os.path.join(self.dir, "ihdst.csv")
        with open(path, "w") as f:
            f.write(ihdst_text)
        r = run("estimate", "--ihdst", path, "--ins", ins or self.ins, "--dut1", "0", "--xp", "0", "--yp", "0")
        self.assertEqual(r.returncode, 1, r.stdout)
        lines = r.stderr.strip().splitlines()
        self.assertEqual(len(lines), 1, r.stderr)
        self.assertIn(expected, lines[0])

    def test_a_directory_or_a_missing_file_is_named_with_the_reason(self):
        r = run("estimate", "--ihdst", self.dir, "--ins", self.ins)
        self.assertEqual(r.returncode, 1)
        self.assertIn(f"{self.dir}: is a directory, not a file", r.stderr)
        missing = os.path.join(self.dir, "nowhere.csv")
        r = run("estimate", "--ihdst", missing, "--ins", self.ins)
        self.assertEqual(r.returncode, 1)
        self.assertIn(f"{missing}: cannot open: No such file or directory", r.stderr)
        r = run("convert", "--in", self.dir)
        self.assertIn(f"{self.dir}: is a directory, not a file", r.stderr)

    def test_a_huge_field_is_cut_to_80_characters_in_the_message(self):
        huge = "x" * 200_000
        self.fails(f"time,qw,qx,qy,qz\n1000.5,{huge},0,0,0\n", f'"{"x" * 80}… (200000 bytes)" is not a number')
        self.fails(f"time,qw,qx,qy,qz\n{huge},1,0,0,0\n", f'time = "{"x" * 80}… (200000 bytes)"')
        r = run("estimate", "--ihdst", os.path.join(self.dir, "ihdst.csv"), "--ins", self.ins)
        self.assertLess(len(r.stderr), 1000)

    def test_unsorted_times(self):
        self.fails("time,qw,qx,qy,qz\n1000.5,1,0,0,0\n1000.1,1,0,0,0\n",
                   "ihdst.csv:3:1 (time): time 1000.1 is not after that of line 2")

    def test_duplicate_times(self):
        self.fails("time,qw,qx,qy,qz\n1000.5,1,0,0,0\n1000.5,1,0,0,0\n", "ihdst.csv:3:1 (time)")

    def test_nan(self):
        self.fails("time,qw,qx,qy,qz\n1000.5,nan,0,0,0\n", "ihdst.csv:2:2 (qw): \"nan\" is not a finite number")

    def test_non_unit_quaternion(self):
        self.fails("time,qw,qx,qy,qz\n1000.5,0.9,0,0,0\n", "ihdst.csv:2:2 (qw): q_is norm = 0.9")

    def test_no_overlap(self):
        self.fails("time,qw,qx,qy,qz\n5000.5,1,0,0,0\n", "no IHDST epoch could be paired")

    def test_missing_column(self):
        self.fails("time,qw,qx,qy\n1000.5,1,0,0\n", "ihdst.csv:1: missing column \"qz\"")

    def test_missing_ins_attitude(self):
        ins = os.path.join(self.dir, "ins-noatt.csv")
        with open(ins, "w") as f:
            f.write("time,lat_deg,lon_deg,alt_m\n1000,1,1,1\n")
        self.fails("time,qw,qx,qy,qz\n1000.5,1,0,0,0\n", "missing the attitude", ins=ins)

    def test_header_mistakes_are_named_with_the_headers_line(self):
        # A semicolon file whose header lacks a column: the message lists what the header does name.
        self.fails("# from the logger\n# v2\ntime;qw;qx;qy\n1000.5;1;0;0\n",
                   'ihdst.csv:3: missing column "qz" (the header names: time, qw, qx, qy; separated by \';\')')
        self.fails("TIME,QW,QX,QY,QZ\n1000.5,1,0,0\n",
                   "ihdst.csv:2:4 (qy): the row has 4 fields; the header has 5 (line 1; fields separated by ',')")

    def test_a_binary_file_is_not_text(self):
        path = os.path.join(self.dir, "ihdst.bin")
        with open(path, "wb") as f:
            f.write(bytes(range(256)) * 4)
        r = run("estimate", "--ihdst", path, "--ins", self.ins, "--dut1", "0")
        self.assertEqual(r.returncode, 1)
        self.assertIn("ihdst.bin:1: not a CSV text file (byte 0x00 at column 1", r.stderr)
        self.assertLess(len(r.stderr), 300)

    def test_a_failed_convert_leaves_no_output_and_an_earlier_output_untouched(self):
        bad = os.path.join(self.dir, "in.csv")
        with open(bad, "w") as f:
            f.write("time,lat_deg,lon_deg,alt_m\n1000,34,108,1000\n1001,34,360,1000\n")
        out = os.path.join(self.dir, "out.csv")
        if os.path.exists(out):
            os.remove(out)  # from an earlier run of the tests
        r = run("convert", "--in", bad, "--out", out, "--dut1", "0")
        self.assertEqual(r.returncode, 1)
        self.assertIn("in.csv:3:3 (lon_deg): lon_deg = 360; must be within [-180, 360)", r.stderr)
        self.assertFalse(os.path.exists(out))
        self.assertEqual([n for n in os.listdir(self.dir) if n.startswith("out.csv")], [])
        with open(out, "w") as f:
            f.write("an earlier output\n")
        self.assertEqual(run("convert", "--in", bad, "--out", out, "--dut1", "0").returncode, 1)
        with open(out) as f:
            self.assertEqual(f.read(), "an earlier output\n")
        self.assertEqual(sorted(n for n in os.listdir(self.dir) if n.startswith("out.csv")), ["out.csv"])
        with open(bad, "w") as f:
            f.write("time,lat_deg,lon_deg,alt_m\n1000,34,108,1000\n")
        self.assertEqual(run("convert", "--in", bad, "--out", out, "--dut1", "0").returncode, 0)
        with open(out) as f:
            self.assertIn("ni_qw", f.read())

    def test_bad_option(self):
        r = run("estimate", "--ihdst", "x", "--ins", "y", "--method", "kalman")
        self.assertEqual(r.returncode, 1)
        self.assertIn("method = \"kalman\"", r.stderr)
        r = run("estimate", "--ihdst", "x", "--ins", "y", "--ins-noise-deg", "0.01,0.01")
        self.assertIn("--ins-noise-deg = \"0.01,0.01\"; expected 3", r.stderr)
        r = run("estimate", "--ihdst", "x", "--ins", "y", "--method", "cls", "--estimate-time-offset")
        self.assertIn("needs method mle", r.stderr)



class Usage(unittest.TestCase):
    COMMANDS = ("convert", "estimate", "simulate", "submit", "stream", "watch", "finalize", "sessions", "summary",
                "health", "report", "errors")

    def test_no_command_lists_every_command_and_exits_2(self):
        # The program checks its command table at start (exit 70 on a flag no command takes):
        # reaching the usage text means the table and the flags agree.
        r = run()
        self.assertEqual(r.returncode, 2, r.stderr)
        listed = [line.split()[0] for line in r.stderr.splitlines() if line.startswith("  ") and line.strip()
                  and not line.startswith("   ")]
        self.assertEqual(tuple(listed), self.COMMANDS)

    def test_an_unknown_command_is_named_and_exits_2(self):
        r = run("estimmate")
        self.assertEqual(r.returncode, 2)
        self.assertIn('unknown command "estimmate"', r.stderr)

    def test_help_per_command_lists_its_options_with_defaults_and_an_example(self):
        for args in (("help", "estimate"), ("estimate", "--help"), ("estimate", "-h")):
            r = run(*args)
            self.assertEqual(r.returncode, 0, args)
            self.assertTrue(r.stdout.startswith("starref estimate --ihdst F --ins F\n"), r.stdout[:80])
            self.assertRegex(r.stdout, r"\n  --outlier-sigma +.*\[5\]\n")
            self.assertIn("\n  --errors-out ", r.stdout)
            self.assertNotIn("--server", r.stdout)  # a submit option
            self.assertIn("Example:\n  starref estimate --ihdst ", r.stdout)
        for args in (("help",), ("-h",), ("--help",)):
            r = run(*args)
            self.assertEqual(r.returncode, 0, args)
            self.assertIn("Commands:", r.stdout)
        r = run("help", "estimmate")
        self.assertEqual(r.returncode, 2)
        self.assertIn('no command "estimmate"', r.stderr)

    def test_every_command_has_help_and_refuses_the_options_of_the_others(self):
        options = {}
        for command in self.COMMANDS:
            r = run("help", command)
            self.assertEqual(r.returncode, 0, command)
            self.assertTrue(r.stdout.startswith(f"starref {command} "), r.stdout[:60])
            options[command] = set(re.findall(r"^  --([a-z0-9-]+) ", r.stdout, re.M))
            self.assertTrue(options[command], command)
            self.assertIn("Example:\n  starref " + command, r.stdout)
        every = set().union(*options.values())
        for command in self.COMMANDS:
            stray = sorted(every - options[command])[0]
            r = run(command, f"--{stray}=1")
            self.assertEqual(r.returncode, 2, (command, stray, r.stderr))
            self.assertIn(f"{command} does not take --{stray}; did you mean ", r.stderr)

    def test_a_flag_of_another_command_is_refused_naming_both(self):
        r = run("estimate", "--ihdst", "a.csv", "--ins", "b.csv", "--server", "127.0.0.1:1")
        self.assertEqual(r.returncode, 2)
        self.assertIn("estimate does not take --server; did you mean stream or submit?", r.stderr)
        r = run("simulate", "--out", os.path.join(SCRATCH, "never"), "--ihdst_time_scale", "utc")
        self.assertEqual(r.returncode, 2)
        self.assertIn("simulate does not take --ihdst-time-scale", r.stderr)
        self.assertFalse(os.path.exists(os.path.join(SCRATCH, "never")))
        # A boolean the command takes, negated, is its own.
        r = run("simulate", "--out", os.path.join(SCRATCH, "signs"), "--duration-s", "2", "--norandom-signs")
        self.assertEqual(r.returncode, 0, r.stderr)

    def test_version(self):
        r = run("--version")
        self.assertEqual((r.returncode, r.stdout.strip()), (0, "starref 0.1.0"))


if __name__ == "__main__":
    os.makedirs(SCRATCH, exist_ok=True)
    unittest.main(argv=[sys.argv[0], "-v"])
