#!/usr/bin/python3
"""CCSDS AEM in and out through the real binaries and server: a simulated flight's tracker file
rewritten as AEMs the way other tools write them (version 2.0 on GPS, version 1.0 on UTC with
the scalar first, B to A, day-of-year epochs and two segments, five-digit quaternions) gives the
estimate of the CSV; estimate, submit, stream and convert read it; --reference-out writes the
reference attitude as AEM, CSV and JSON, and what starref writes it reads back; --errors-out F.json.

  aem_cli_test.py BUILD_DIR SOURCE_DIR SCRATCH_DIR
"""
import bisect
import datetime
import json
import math
import os

import harness
from harness import EOP, SCRATCH, cli, csv_rows, ns, without_ids

GPS_EPOCH = datetime.datetime(1980, 1, 6)
GPS_MINUS_UTC_NS = 18_000_000_000  # 2017 to 2025 (the simulated flight is in 2019)


def calendar(t_ns, day_of_year=False):
    """Nanoseconds after 1980-01-06T00:00:00 of a uniform scale as its calendar reading."""
    days, ns_of_day = divmod(t_ns, 86_400_000_000_000)
    d = (GPS_EPOCH + datetime.timedelta(days=days)).date()
    s, frac = divmod(ns_of_day, 1_000_000_000)
    date = f"{d.year:04d}-{d.timetuple().tm_yday:03d}" if day_of_year else d.isoformat()
    return f"{date}T{s // 3600:02d}:{s // 60 % 60:02d}:{s % 60:02d}.{frac:09d}"


def qmul(a, b):
    aw, ax, ay, az = a
    bw, bx, by, bz = b
    return (aw * bw - ax * bx - ay * by - az * bz, aw * bx + ax * bw + ay * bz - az * by,
            aw * by - ax * bz + ay * bw + az * bx, aw * bz + ax * by - ay * bx + az * bw)


def qconj(q):
    return (q[0], -q[1], -q[2], -q[3])


def angle(a, b):
    d = qmul(qconj(a), b)
    n = math.sqrt(sum(c * c for c in a)) * math.sqrt(sum(c * c for c in b))
    return 2 * math.asin(min(1.0, math.sqrt(d[1] ** 2 + d[2] ** 2 + d[3] ** 2) / n))


def from_euler_deg(roll, pitch, yaw):
    """Z-Y-X (design §2): C = Rz(yaw) Ry(pitch) Rx(roll)."""
    def axis(k, deg):
        h = math.radians(deg) / 2
        q = [math.cos(h), 0.0, 0.0, 0.0]
        q[k] = math.sin(h)
        return tuple(q)
    return qmul(qmul(axis(3, yaw), axis(2, pitch)), axis(1, roll))


def q_ne(lat_deg, lon_deg):
    """C_e^n for NED at a geodetic position, as a quaternion (the closed form of its matrix)."""
    la, lo = math.radians(lat_deg), math.radians(lon_deg)
    m = [[-math.sin(la) * math.cos(lo), -math.sin(la) * math.sin(lo), math.cos(la)],
         [-math.sin(lo), math.cos(lo), 0.0],
         [-math.cos(la) * math.cos(lo), -math.cos(la) * math.sin(lo), -math.sin(la)]]
    w = math.sqrt(max(0.0, 1 + m[0][0] + m[1][1] + m[2][2])) / 2
    if w > 0.1:
        return (w, (m[2][1] - m[1][2]) / (4 * w), (m[0][2] - m[2][0]) / (4 * w), (m[1][0] - m[0][1]) / (4 * w))
    x = math.sqrt(max(0.0, 1 + m[0][0] - m[1][1] - m[2][2])) / 2
    return ((m[2][1] - m[1][2]) / (4 * x), x, (m[0][1] + m[1][0]) / (4 * x), (m[0][2] + m[2][0]) / (4 * x))


def read_aem_quaternions(path):
    """(epoch text, (w, x, y, z)) of an AEM 2.0 that starref wrote (Q1 Q2 Q3 QC)."""
    rows, inside = [], False
    with open(path) as f:
        for line in f:
            line = line.strip()
            if line in ("DATA_START", "DATA_STOP"):
                inside = line == "DATA_START"
            elif inside and line:
                e, q1, q2, q3, qc = line.split()
                rows.append((e, (float(qc), float(q1), float(q2), float(q3))))
    return rows


class AemFlights(harness.OneServer):
    @classmethod
    def setUpClass(cls):
        super().setUpClass()
        cls.dir = os.path.join(SCRATCH, "aem")
        os.makedirs(cls.dir, exist_ok=True)
        cls.ihdst, cls.ins = harness.simulated("aem-figure8", "--duration-s", "300", "--seed", "23")
        cls.tracker = [(ns(r["time"]), tuple(float(r[k]) for k in ("qw", "qx", "qy", "qz")))
                       for r in csv_rows(cls.ihdst)]
        cls.csv_summary = cls.estimate("--ihdst", cls.ihdst)
        rows = cls.tracker
        # Version 2.0 on GPS: Q1 Q2 Q3 QC, A to B.
        cls.v2 = cls.write("v2-gps.aem", ["CCSDS_AEM_VERS = 2.0", "CREATION_DATE = 2026-12-21T10:00:00",
                                          "ORIGINATOR = OTHER_TOOL"],
                           [(["REF_FRAME_A = ICRF", "REF_FRAME_B = STARTRACKER_1", "TIME_SYSTEM = GPS",
                              f"START_TIME = {calendar(rows[0][0])}", f"STOP_TIME = {calendar(rows[-1][0])}",
                              "ATTITUDE_TYPE = QUATERNION"],
                             [f"{calendar(t)} {q[1]!r} {q[2]!r} {q[3]!r} {q[0]!r}" for t, q in rows])])
        # Version 1.0 on UTC: QC first, B to A (the conjugate), day-of-year epochs, two segments
        # sharing their boundary row.
        half = len(rows) // 2

        def v1_segment(part):
            utc = [calendar(t - GPS_MINUS_UTC_NS, day_of_year=True) for t, _ in part]
            return (["COMMENT a second segment after a manoeuvre", "OBJECT_NAME = TEST", "OBJECT_ID = UNKNOWN",
                     "REF_FRAME_A = GCRF", "REF_FRAME_B = SC_BODY_1", "ATTITUDE_DIR = B2A", "TIME_SYSTEM = UTC",
                     f"START_TIME = {utc[0]}", f"USEABLE_START_TIME = {utc[0]}", f"USEABLE_STOP_TIME = {utc[-1]}",
                     f"STOP_TIME = {utc[-1]}", "ATTITUDE_TYPE = QUATERNION/RATE", "QUATERNION_TYPE = FIRST"],
                    [f"{e}  {q[0]!r} {-q[1]!r} {-q[2]!r} {-q[3]!r} 0.1 0.2 0.3" for e, (_, q) in zip(utc, part)])
        cls.v1 = cls.write("v1-utc.aem", ["CCSDS_AEM_VERS = 1.0", "CREATION_DATE = 2026-355T10:00:00",
                                          "ORIGINATOR = OTHER_TOOL"],
                           [v1_segment(rows[:half + 1]), v1_segment(rows[half:])])
        # Five significant digits, as real files print them.
        cls.short = cls.write("short.aem", ["CCSDS_AEM_VERS = 2.0", "CREATION_DATE = 2026-12-21T10:00:00",
                                            "ORIGINATOR = OTHER_TOOL"],
                              [(["REF_FRAME_A = EME2000", "REF_FRAME_B = STARTRACKER_1", "TIME_SYSTEM = GPS",
                                 "ATTITUDE_TYPE = QUATERNION"],
                                [f"{calendar(t)} {q[1]:.5f} {q[2]:.5f} {q[3]:.5f} {q[0]:.5f}" for t, q in rows])])

    @classmethod
    def write(cls, name, header, segments):
        path = os.path.join(cls.dir, name)
        with open(path, "w") as f:
            f.write("\n".join(header) + "\n")
            for meta, data in segments:
                f.write("\nMETA_START\n" + "\n".join(meta) + "\nMETA_STOP\n\nDATA_START\n" + "\n".join(data) +
                        "\nDATA_STOP\n")
        return path

    @classmethod
    def estimate(cls, *args, exit_code=0):
        r = cli("estimate", "--ins", cls.ins, "--eop", EOP, *args, exit_code=exit_code)
        return json.loads(r.stdout.strip().splitlines()[-1])

    def assert_same_estimate(self, a, b, delta_deg):
        for key in ("installation_error_deg", "misalignment_error_deg"):
            for axis in ("roll", "pitch", "yaw"):
                self.assertAlmostEqual(a[key][axis], b[key][axis], delta=delta_deg, msg=f"{key}.{axis}")
        self.assertEqual(a["epochs"]["paired"], b["epochs"]["paired"])

    def test_version_two_on_gps_gives_the_csv_estimate(self):
        s = self.estimate("--ihdst", self.v2)
        self.assert_same_estimate(s, self.csv_summary, 1e-12)
        self.assertEqual(s["time_scale"], "TIME_SCALE_GPS")

    def test_version_one_on_utc_scalar_first_b_to_a_in_two_segments(self):
        s = self.estimate("--ihdst", self.v1)
        self.assert_same_estimate(s, self.csv_summary, 1e-9)
        self.assertEqual(s["time_scale"], "TIME_SCALE_UTC")
        self.assertTrue(any("segment 2 at or before the last row used" in w for w in s["warnings"]), s["warnings"])

    def test_five_digit_quaternions_in_eme2000_are_accepted(self):
        s = self.estimate("--ihdst", self.short)
        sigma = self.csv_summary["installation_error_sigma_deg"]
        for axis in ("roll", "pitch", "yaw"):
            self.assertAlmostEqual(s["installation_error_deg"][axis], self.csv_summary["installation_error_deg"][axis],
                                   delta=0.5 * sigma[axis])

    def test_submit_and_stream_read_an_aem_and_equal_the_offline_estimate(self):
        offline = without_ids(self.estimate("--ihdst", self.v1))
        submitted = cli("submit", "--server", self.server.address, "--ihdst", self.v1, "--ins", self.ins,
                        "--eop", EOP)
        # The reader's warning (the row shared by the two segments) is the command's, on stderr.
        self.assertIn("a row of segment 2 at or before the last row used", submitted.stderr)
        offline["warnings"] = [w for w in offline["warnings"] if "segment 2" not in w]
        self.assertEqual(without_ids(json.loads(submitted.stdout.strip().splitlines()[-1])), offline)
        streamed = cli("stream", "--server", self.server.address, "--ihdst", self.v2, "--ins", self.ins, "--eop", EOP,
                       "--rate", "0").stdout
        self.assertEqual(without_ids(json.loads(streamed.strip().splitlines()[-1])),
                         without_ids(self.estimate("--ihdst", self.v2)))

    def test_the_time_system_is_the_files_own(self):
        r = cli("estimate", "--ihdst", self.v2, "--ins", self.ins, "--eop", EOP, "--ihdst-time-scale", "tai",
                check=False)
        self.assertNotEqual(r.returncode, 0)
        self.assertIn("TIME_SYSTEM = GPS, but --ihdst-time-scale tai was given", r.stderr)
        self.assertIn("v2-gps.aem:", r.stderr)
        # --time-scale is for the CSV files: the INS file here, which is GPS too.
        s = self.estimate("--ihdst", self.v1, "--time-scale", "gps")
        self.assertEqual(s["time_scale"], "TIME_SCALE_UTC")

    def test_an_aem_is_no_ins_file(self):
        r = cli("estimate", "--ihdst", self.ihdst, "--ins", self.v2, "--eop", EOP, check=False)
        self.assertEqual(r.returncode, 1)
        self.assertIn("is a CCSDS AEM, which holds attitudes only", r.stderr)
        r = cli("submit", "--server", self.server.address, "--ihdst", self.ihdst, "--ins", self.v2, "--eop", EOP,
                check=False)
        self.assertEqual(r.returncode, 1)
        self.assertIn("is a CCSDS AEM, which holds attitudes only", r.stderr)

    def test_convert_an_aem_at_a_fixed_site_equals_the_csv_with_that_site(self):
        site = os.path.join(self.dir, "site.csv")
        with open(site, "w") as f:
            f.write("# time_scale: gps\ntime,lat_deg,lon_deg,alt_m,qw,qx,qy,qz\n")
            for r in csv_rows(self.ihdst)[:500]:
                f.write(f"{r['time']},45.5,-73.25,120,{r['qw']},{r['qx']},{r['qy']},{r['qz']}\n")
        a, b = os.path.join(self.dir, "from-aem.csv"), os.path.join(self.dir, "from-csv.csv")
        cli("convert", "--in", self.v2, "--position", "45.5,-73.25,120", "--eop", EOP, "--out", a)
        cli("convert", "--in", site, "--eop", EOP, "--out", b)
        with open(a) as f:
            self.assertEqual(f.readline(), "# time_scale: gps\n")
            self.assertTrue(f.readline().startswith("# written_by: starref "))
        ra, rb = csv_rows(a), csv_rows(b)
        self.assertEqual(len(ra), len(self.tracker))
        for x, y in zip(ra, rb):
            self.assertEqual(x["time"], y["time"])
            q = [float(x[k]) for k in ("ns_qw", "ns_qx", "ns_qy", "ns_qz")]
            p = [float(y[k]) for k in ("ns_qw", "ns_qx", "ns_qy", "ns_qz")]
            self.assertLess(angle(q, p), 1e-12)
        r = cli("convert", "--in", self.v2, "--eop", EOP, "--out", a, check=False)
        self.assertEqual(r.returncode, 1)
        self.assertIn("--position LAT_DEG,LON_DEG,ALT_M", r.stderr)

    def test_reference_out_as_aem_csv_and_json_reads_back(self):
        out = {k: os.path.join(self.dir, f"reference-{k}") for k in
               ("itrf.aem", "gcrf.aem", "eme2000.aem", "ned.csv", "ned.json")}
        s = self.estimate("--ihdst", self.ihdst, "--reference-out", out["itrf.aem"], "--flight-id", "FT-7")
        self.estimate("--ihdst", self.ihdst, "--reference-out", out["gcrf.aem"], "--reference-frame", "gcrf")
        self.estimate("--ihdst", self.ihdst, "--reference-out", out["eme2000.aem"], "--reference-frame", "EME2000")
        self.estimate("--ihdst", self.ihdst, "--reference-out", out["ned.csv"])
        self.estimate("--ihdst", self.ihdst, "--reference-out", out["ned.json"])
        paired = s["epochs"]["paired"]
        x = from_euler_deg(*(s["installation_error_deg"][a] for a in ("roll", "pitch", "yaw")))
        tracker = dict(self.tracker)

        # GCRF: q_is ⊗ X̂ at each paired tracker epoch, read back by starref as a tracker file.
        back = os.path.join(self.dir, "reference-gcrf-back.csv")
        cli("convert", "--in", out["gcrf.aem"], "--position", "0,0,0", "--eop", EOP, "--out", back)
        gcrf = csv_rows(back)
        self.assertEqual(len(gcrf), paired)
        for r in gcrf[::50]:
            expected = qmul(tracker[ns(r["time"])], x)
            self.assertLess(angle([float(r[k]) for k in ("qw", "qx", "qy", "qz")], expected), 1e-9)
        # EME2000 reads back to the same GCRS attitudes; its own numbers carry the frame bias.
        back2 = os.path.join(self.dir, "reference-eme2000-back.csv")
        cli("convert", "--in", out["eme2000.aem"], "--position", "0,0,0", "--eop", EOP, "--out", back2)
        for r, r2 in zip(gcrf, csv_rows(back2)):
            self.assertLess(angle([float(r[k]) for k in ("qw", "qx", "qy", "qz")],
                                  [float(r2[k]) for k in ("qw", "qx", "qy", "qz")]), 1e-9)
        raw_gcrf, raw_eme = read_aem_quaternions(out["gcrf.aem"]), read_aem_quaternions(out["eme2000.aem"])
        self.assertAlmostEqual(math.degrees(angle(raw_gcrf[0][1], raw_eme[0][1])) * 3.6e6, 23, delta=3)  # mas

        # ITRF: C_n^e ⊗ (A X̂) with the INS position at the epoch; the NED CSV holds A X̂.
        with open(out["itrf.aem"]) as f:
            text = f.read()
        for line in ("CCSDS_AEM_VERS = 2.0", "REF_FRAME_A = ITRF", "REF_FRAME_B = IMU_FRAME_1", "TIME_SYSTEM = GPS",
                     "OBJECT_NAME = FT-7", "COMMENT written_by: starref "):
            self.assertIn(line, text)
        itrf = read_aem_quaternions(out["itrf.aem"])
        ned = csv_rows(out["ned.csv"])
        self.assertEqual(len(itrf), paired)
        self.assertEqual(len(ned), paired)
        ins = csv_rows(self.ins)
        ins_t = [ns(r["time"]) for r in ins]
        for (epoch, q_eg), r in list(zip(itrf, ned))[::97]:
            t = ns(r["time"])
            self.assertEqual(epoch, calendar(t))
            k = bisect.bisect_left(ins_t, t)
            f = (t - ins_t[k - 1]) / (ins_t[k] - ins_t[k - 1])
            lat, lon = ((1 - f) * float(ins[k - 1][c]) + f * float(ins[k][c]) for c in ("lat_deg", "lon_deg"))
            q_ng = [float(r[c]) for c in ("qw", "qx", "qy", "qz")]
            self.assertLess(angle(q_eg, qmul(qconj(q_ne(lat, lon)), q_ng)), 1e-8)
        with self.assertRaises(AssertionError):  # ITRF is not inertial: no tracker file
            cli("convert", "--in", out["itrf.aem"], "--position", "0,0,0", "--eop", EOP)

        # The JSON holds the CSV's columns.
        with open(out["ned.json"]) as f:
            doc = json.load(f)
        self.assertTrue(doc["written_by"].startswith("starref "))
        self.assertEqual(doc["time_scale"], "gps")
        self.assertEqual(doc["frame"], "NED")
        self.assertEqual(doc["rows"], paired)
        for i in range(0, paired, 211):
            self.assertEqual(doc["columns"]["time"][i], float(ned[i]["time"]))
            for c in ("qw", "qx", "qy", "qz", "roll_deg", "pitch_deg", "yaw_deg"):
                self.assertEqual(doc["columns"][c][i], float(ned[i][c]))

    def test_reference_out_refuses_what_it_cannot_write(self):
        r = cli("estimate", "--ihdst", self.ihdst, "--ins", self.ins, "--eop", EOP, "--reference-out",
                os.path.join(self.dir, "ref.txt"), check=False)
        self.assertIn("name the file .aem (CCSDS AEM 2.0), .csv or .json", r.stderr)
        r = cli("estimate", "--ihdst", self.ihdst, "--ins", self.ins, "--eop", EOP, "--reference-out",
                os.path.join(self.dir, "ref.csv"), "--reference-frame", "GCRF", check=False)
        self.assertIn("--reference-frame is for --reference-out F.aem", r.stderr)
        r = cli("estimate", "--ihdst", self.ihdst, "--ins", self.ins, "--eop", EOP, "--reference-out",
                os.path.join(self.dir, "ref.aem"), "--reference-frame", "TEME", check=False)
        self.assertIn('--reference-frame = "TEME"; must be ITRF, GCRF or EME2000', r.stderr)

    def test_errors_out_json_holds_the_csvs_columns(self):
        c, j = os.path.join(self.dir, "errors.csv"), os.path.join(self.dir, "errors.json")
        self.estimate("--ihdst", self.ihdst, "--errors-out", c)
        self.estimate("--ihdst", self.ihdst, "--errors-out", j)
        with open(c) as f:
            self.assertEqual(f.readline(), "# time_scale: gps\n")
            self.assertTrue(f.readline().startswith("# written_by: starref "))
        rows = csv_rows(c)
        with open(j) as f:
            doc = json.load(f)
        self.assertEqual(doc["time_scale"], "gps")
        self.assertEqual(doc["rows"], len(rows))
        self.assertEqual(list(doc["columns"]), list(rows[0]))
        for i in range(0, len(rows), 137):
            self.assertEqual(doc["columns"]["time"][i], float(rows[i]["time"]))
            self.assertEqual(doc["columns"]["outlier"][i], rows[i]["outlier"] == "1")
            for k in rows[0]:
                if k not in ("time", "outlier"):
                    self.assertAlmostEqual(doc["columns"][k][i], float(rows[i][k]), delta=6e-10)

    def test_every_file_starref_writes_names_its_scale_and_version(self):
        for path in (self.ihdst, self.ins):
            with open(path) as f:
                head = f.read(600)
            self.assertIn("# time_scale: gps\n", head)
            self.assertIn("# written_by: starref ", head)


if __name__ == "__main__":
    harness.main()
