#!/usr/bin/python3
"""The dashboard and the flight report in a real browser: Debian's headless Chromium driven by
Selenium against the real server on 127.0.0.1. The sessions page lists a flight being streamed;
its live page follows the running estimates the gRPC stream receives and turns into the report
at finalisation; the report's values are the summary's; its charts are drawn with every epoch;
nothing is fetched from another origin and the console stays clean; `starref report` writes a
file that opens from file:// with the same values; printing gives a PDF holding the X/Y table.
Screenshots and the PDF's pages are kept in BUILD_DIR/test-artifacts/web.

  web_test.py BUILD_DIR SOURCE_DIR SCRATCH_DIR
"""
import json
import math
import os
import shutil
import subprocess
import tempfile
import threading
import time
import unittest
import base64

from selenium import webdriver
from selenium.webdriver.chrome.service import Service

import harness
from harness import BUILD, EOP, SCRATCH, STARREF, Server, cli, simulated, tokens_file

ARTIFACTS = os.path.join(BUILD, "test-artifacts", "web")
AXES = ("roll", "pitch", "yaw")
# How long a page may take to show what the server has (polls every 2 s, redraws within 0.25 s).
PAGE_WAIT_S = 30
# Flight of the live tests: 240 s at 25 Hz streamed at 8x, so about 30 s live with 6,000 epochs
# (fewer than the 10,000 the report draws before it spaces them out).
FLIGHT_S = 240
STREAM_RATE = 8


def browser():
    options = webdriver.ChromeOptions()
    profile = tempfile.mkdtemp(prefix="chromium-", dir=SCRATCH)
    for arg in ("--headless=new", "--no-sandbox", "--disable-gpu", "--disable-dev-shm-usage", "--window-size=1280,800",
                "--no-first-run", "--disable-extensions", "--disable-background-networking",
                "--disable-component-update", "--disable-sync", f"--user-data-dir={profile}",
                # Every tab renders as a screen of its own would (a hidden tab's timers are slowed).
                "--disable-background-timer-throttling", "--disable-renderer-backgrounding",
                "--disable-backgrounding-occluded-windows"):
        options.add_argument(arg)
    options.binary_location = "/usr/bin/chromium"
    options.set_capability("goog:loggingPrefs", {"browser": "ALL", "performance": "ALL"})
    driver = webdriver.Chrome(service=Service("/usr/bin/chromedriver"), options=options)
    driver.set_page_load_timeout(60)
    return driver


def wait_for(what, check, timeout=PAGE_WAIT_S, every=0.2):
    deadline = time.monotonic() + timeout
    last = None
    while time.monotonic() < deadline:
        last = check()
        if last:
            return last
        time.sleep(every)
    raise AssertionError(f"timed out waiting for {what} (last: {last!r})")


FIELDS_JS = """
return [...document.querySelectorAll('[data-field][data-value]')]
  .filter(e => e.offsetParent !== null || e.closest('.report-only,.live-only') === null)
  .map(e => ({field: e.getAttribute('data-field'), value: e.getAttribute('data-value'), text: e.textContent}));
"""

# A chart is drawn when its canvas holds pixels of the series' colours.
CANVAS_INKED_JS = """
const g = window.starrefCharts[arguments[0]];
if (!g) return -1;
const c = g.hidden_;
const data = c.getContext('2d').getImageData(0, 0, c.width, c.height).data;
let inked = 0;
for (let i = 3; i < data.length; i += 4) if (data[i] > 0) inked++;
return inked;
"""


def fields(driver):
    return driver.execute_script(FIELDS_JS)


def field(driver, path):
    for f in fields(driver):
        if f["field"] == path:
            return f
    return None


def get(obj, path):
    for part in path.split("."):
        if not isinstance(obj, dict) or part not in obj:
            return None
        obj = obj[part]
    return obj


def decimals_for(sigma):
    """The page's rule, from the issue: as many decimals as σ warrants, down to a tenth of σ."""
    return max(0, min(9, math.ceil(-math.log10(sigma)) + 1))


def console_errors(driver):
    return [e for e in driver.get_log("browser") if e["level"] == "SEVERE"]


def requested_urls(driver):
    urls = []
    for entry in driver.get_log("performance"):
        message = json.loads(entry["message"])["message"]
        # The browser's own pages (its new-tab page, loading as it starts) are not ours.
        if message["method"] == "Network.requestWillBeSent" and \
                not message["params"].get("documentURL", "").startswith("chrome://"):
            urls.append(message["params"]["request"]["url"])
    return urls


def save_screenshot(driver, name):
    os.makedirs(ARTIFACTS, exist_ok=True)
    height = driver.execute_script("return document.documentElement.scrollHeight")
    driver.set_window_size(1280, max(800, height))
    driver.save_screenshot(os.path.join(ARTIFACTS, name + ".png"))
    driver.set_window_size(1280, 800)


class TheDashboardAndTheReport(unittest.TestCase):
    """One flight streamed through one server, watched in the browser from start to report."""

    @classmethod
    def setUpClass(cls):
        cls.server = Server("--http-listen", "127.0.0.1:0")
        cls.http_port = cls.server.http_port
        cls.origin = f"http://127.0.0.1:{cls.http_port}"
        cls.ihdst, cls.ins = simulated("web-aircraft", "--duration-s", str(FLIGHT_S), "--seed", "19")
        cls.driver = browser()
        cls.stream_lines = []
        cls.stream = subprocess.Popen([STARREF, "stream", "--server", cls.server.address, "--ihdst", cls.ihdst,
                                       "--ins", cls.ins, "--eop", EOP, "--rate", str(STREAM_RATE), "--flight-id",
                                       "WEB-1"], stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)
        cls.reader = threading.Thread(target=lambda: cls.stream_lines.extend(cls.stream.stdout), daemon=True)
        cls.reader.start()
        cls.session_id = wait_for("the session", cls.first_session_id)

    @classmethod
    def first_session_id(cls):
        for line in list(cls.stream_lines):
            return json.loads(line)["session_id"]
        return None

    @classmethod
    def tearDownClass(cls):
        cls.driver.quit()
        if cls.stream.poll() is None:
            cls.stream.kill()
        cls.stream.wait()
        cls.server.stop()

    def elsewhere(self, urls):
        """What the page asked for outside its origin (the empty favicon is a data: URL)."""
        return [u for u in urls if not u.startswith((self.origin + "/", "data:"))]

    def running_estimates(self):
        """As the gRPC stream gave them, each number as the text the command line printed."""
        return [json.loads(line, parse_float=str, parse_int=str) for line in list(self.stream_lines)]

    def test_1_the_sessions_page_lists_the_streamed_flight_and_updates_it(self):
        d = self.driver
        d.get_log("performance")  # what the browser did before this page (its new-tab page)
        d.get_log("browser")
        d.get(self.origin + "/")
        row = f'[data-session-id="{self.session_id}"]'
        wait_for("the flight's row", lambda: d.find_elements("css selector", row))
        paired = lambda: int(d.find_element("css selector", row + ' [data-field="epochs.paired"]')
                             .get_attribute("data-value") or 0)
        first = wait_for("paired epochs", paired)
        self.assertEqual(d.find_element("css selector", row + ' [data-field="state"]').get_attribute("data-value"),
                         "SESSION_STATE_ACTIVE")
        self.assertEqual(d.find_element("css selector", row + ' [data-field="config.flight_id"]').text, "WEB-1")
        wait_for("the row to update", lambda: paired() > first)
        save_screenshot(d, "sessions")
        self.assertEqual(console_errors(d), [])
        self.assertEqual(self.elsewhere(requested_urls(d)), [])

    def test_2_the_live_page_follows_the_running_estimates_then_becomes_the_report(self):
        d = self.driver
        d.get_log("browser")
        d.get_log("performance")
        d.get(f"{self.origin}/sessions/{self.session_id}")
        wait_for("live mode", lambda: d.execute_script("return document.body.classList.contains('live')"))
        seen = set()

        def compared_with_grpc():
            page = {f["field"]: f for f in fields(d)}
            paired = page.get("epochs.paired")
            if paired is None:
                return False
            by_epochs = {e["epochs"]["paired"]: e for e in self.running_estimates()}
            e = by_epochs.get(paired["value"])
            if e is None:
                return False
            for block, sigma_block in (("installation_error_deg", "installation_error_sigma_deg"),
                                       ("misalignment_error_deg", "misalignment_error_sigma_deg")):
                for a in AXES:
                    value, sigma = e[block][a], e[sigma_block][a]
                    shown = page[f"{block}.{a}"]
                    self.assertEqual(shown["value"], value)  # the JSON's text, character for character
                    self.assertEqual(shown["text"], f"{float(value):.{decimals_for(float(sigma))}f}")
                    self.assertEqual(page[f"{sigma_block}.{a}"]["value"], sigma)
            for a in AXES:
                self.assertEqual(page[f"ame_after_deg.{a}.std"]["value"], e["ame_after_deg"][a]["std"])
            # A running estimate has no outlier count: none is shown.
            self.assertNotIn("epochs.outliers", page)
            self.assertEqual(page["observability"]["value"], e["observability"])
            self.assertEqual(page["verdict"]["value"], e["verdict"])
            self.assertEqual(page.get("observability_advice", {}).get("value", ""), e["observability_advice"])
            seen.add(int(paired["value"]))
            return len(seen) >= 3  # three different estimates, each shown as it came

        wait_for("three running estimates shown as gRPC sent them", compared_with_grpc, timeout=60, every=0.5)
        wait_for("the convergence chart", lambda: d.execute_script(CANVAS_INKED_JS, "convergence-x") > 500)
        wait_for("the recent errors trace", lambda: d.execute_script(CANVAS_INKED_JS, "recent-after") > 500)
        # No layout jumps while live: the charts keep their place between estimates.
        top = lambda: d.execute_script(
            "return document.querySelector('[data-chart=\"recent-after\"]').getBoundingClientRect().top")
        before = top()
        time.sleep(2)
        self.assertEqual(top(), before)
        save_screenshot(d, "session-live")

        # The stream ends by finalising: the same page, never reloaded, turns into the report.
        self.assertEqual(self.stream.wait(timeout=120), 0, self.stream.stderr.read())
        wait_for("the report", lambda: d.execute_script("return document.body.getAttribute('data-ready')") == "report",
                 timeout=60)
        self.assertEqual(console_errors(d), [])  # the event stream was closed, not broken
        urls = requested_urls(d)
        self.assertTrue(urls)
        self.assertEqual(self.elsewhere(urls), [])
        self.assertEqual(len([u for u in urls if u.endswith("/watch")]), 1)  # opened once, never reopened
        save_screenshot(d, "session-report")

    def summary(self):
        """The summary over gRPC, each number as the text the command line printed."""
        out = cli("summary", "--server", self.server.address, "--session", self.session_id).stdout
        return json.loads(out, parse_float=str, parse_int=str)

    # Every value of the summary the report must show (with the statistics' 42 below).
    REPORT_FIELDS = (["verdict", "verdict_reasons", "observability", "observability_advice", "weakest_direction",
                      "weakest_direction_sigma_deg", "time_offset_s", "time_offset_sigma_s", "fit_chi2_per_dof",
                      "fit_dof", "epochs.paired", "epochs.unpaired", "epochs.outliers", "warnings"] +
                     [f"{b}.{a}" for b in ("installation_error_deg", "installation_error_sigma_deg",
                                           "misalignment_error_deg", "misalignment_error_sigma_deg") for a in AXES] +
                     [f"{w}.{a}.{c}" for w in ("ame_before_deg", "ame_after_deg") for a in AXES
                      for c in ("mean", "std", "rms", "max_abs", "p50_abs", "p95_abs", "p99_abs")])

    def assertPageShowsSummary(self, d, summary):
        shown = {f["field"]: f for f in fields(d)}
        for path in self.REPORT_FIELDS:
            self.assertIn(path, shown, path)
            expected = get(summary, path)
            value = shown[path]["value"]
            if isinstance(expected, (list, dict)):
                self.assertEqual(json.loads(value), json.loads(json.dumps(expected)), path)
            else:
                self.assertEqual(value, str(expected), path)  # numbers: the JSON's text exactly
        paired = int(summary["epochs"]["paired"])
        for chart in ("errors-before", "errors-after"):
            self.assertEqual(d.execute_script("return window.starrefCharts[arguments[0]].numRows()", chart), paired)
            self.assertGreater(d.execute_script(CANVAS_INKED_JS, chart), 2000, chart)
        for chart in ("histogram-before", "histogram-after"):
            self.assertGreater(d.execute_script(CANVAS_INKED_JS, chart), 2000, chart)
        # The table in words: X roll to the decimals its σ warrants, σ in arcseconds.
        x = float(summary["installation_error_deg"]["roll"])
        sigma = float(summary["installation_error_sigma_deg"]["roll"])
        self.assertEqual(field(d, "installation_error_deg.roll")["text"], f"{x:.{decimals_for(sigma)}f}")

    def test_3_the_report_shows_the_summary_and_every_epoch(self):
        self.assertEqual(self.stream.wait(timeout=120), 0)
        d = self.driver
        d.get_log("browser")
        d.get_log("performance")
        d.get(f"{self.origin}/sessions/{self.session_id}")
        wait_for("the report", lambda: d.execute_script("return document.body.getAttribute('data-ready')") == "report")
        summary = self.summary()
        self.assertPageShowsSummary(d, summary)
        self.assertEqual(console_errors(d), [])
        self.assertEqual(self.elsewhere(requested_urls(d)), [])
        # Provenance from the session as the server describes it.
        self.assertEqual(field(d, "session.server_version")["value"], "0.1.0")
        self.assertIn("daily rows sent with the session (MJD", field(d, "session.earth_orientation_source")["value"])

        # Printing (what "print to PDF" gives): A4 pages whose text holds the X/Y table.
        pdf = base64.b64decode(d.execute_cdp_cmd("Page.printToPDF", {
            "paperWidth": 8.27, "paperHeight": 11.69, "printBackground": False, "preferCSSPageSize": True})["data"])
        os.makedirs(ARTIFACTS, exist_ok=True)
        pdf_path = os.path.join(ARTIFACTS, "report.pdf")
        with open(pdf_path, "wb") as f:
            f.write(pdf)
        text = subprocess.run(["pdftotext", "-layout", pdf_path, "-"], capture_output=True, text=True, check=True).stdout
        self.assertIn("X, installation error", text)
        self.assertIn("Y, INS misalignment", text)
        self.assertIn(field(d, "installation_error_deg.roll")["text"], text)
        self.assertIn(field(d, "misalignment_error_deg.yaw")["text"], text)
        info = subprocess.run(["pdfinfo", pdf_path], capture_output=True, text=True, check=True).stdout
        pages = int(next(line.split()[-1] for line in info.splitlines() if line.startswith("Pages:")))
        size = next(line for line in info.splitlines() if line.startswith("Page size:"))
        self.assertIn("(A4)", size)
        self.assertGreaterEqual(pages, 3)  # the tables, then four figures at two per page
        subprocess.run(["pdftoppm", "-png", "-r", "60", pdf_path, os.path.join(ARTIFACTS, "report-page")], check=True)

    def test_4_the_report_file_opens_alone_with_the_same_values(self):
        self.assertEqual(self.stream.wait(timeout=120), 0)
        path = os.path.join(SCRATCH, "WEB-1.html")
        r = cli("report", "--server", self.server.address, "--session", self.session_id, "--out", path, check=False)
        self.assertIn(r.returncode, (0, 3), r.stderr)  # 3: the verdict is not OK, said on stderr
        self.assertIn("wrote " + path, r.stderr)
        d = self.driver
        d.get_log("browser")
        d.get_log("performance")
        d.get("file://" + path)
        wait_for("the report", lambda: d.execute_script("return document.body.getAttribute('data-ready')") == "report")
        self.assertPageShowsSummary(d, self.summary())
        self.assertEqual(console_errors(d), [])
        self.assertEqual([u for u in requested_urls(d) if not u.startswith(("file://", "data:", "blob:"))], [])
        save_screenshot(d, "report-file")


class TheOfflineReport(unittest.TestCase):
    def test_the_report_of_the_files_is_the_estimate_of_the_files(self):
        ihdst, ins = simulated("web-offline", "--duration-s", "120", "--seed", "23")
        estimate = json.loads(cli("estimate", "--ihdst", ihdst, "--ins", ins, "--eop", EOP).stdout)
        path = os.path.join(SCRATCH, "offline.html")
        r = cli("report", "--ihdst", ihdst, "--ins", ins, "--eop", EOP, "--out", path, "--flight-id", "OFF-1")
        self.assertIn("wrote", r.stderr)
        d = browser()
        try:
            d.get("file://" + path)
            wait_for("the report", lambda: d.execute_script("return document.body.getAttribute('data-ready')") == "report")
            for path_ in ("installation_error_deg.roll", "misalignment_error_deg.pitch", "ame_after_deg.yaw.std",
                          "ame_before_deg.roll.p95_abs", "epochs.paired", "verdict", "observability"):
                shown = field(d, path_)
                expected = get(estimate, path_)
                self.assertEqual(float(shown["value"]) if isinstance(expected, (int, float)) else shown["value"],
                                 expected, path_)
            self.assertEqual(field(d, "config.flight_id")["value"], "OFF-1")
            self.assertEqual(d.execute_script("return window.starrefCharts['errors-after'].numRows()"),
                             estimate["epochs"]["paired"])
            provenance = d.find_element("id", "provenance").text
            self.assertIn("eopc04_IAU2000.2015-2022", provenance)
            self.assertEqual(field(d, "session.ihdst_samples")["value"], "3000")  # 120 s at 25 Hz
            self.assertEqual(field(d, "session.ins_samples")["value"], "12001")   # and at 100 Hz
            self.assertEqual(field(d, "session.server_version")["value"], "0.1.0")
            self.assertEqual(field(d, "session.config.estimator.method")["text"], "MLE")  # as --method [mle] set it
            self.assertEqual(console_errors(d), [])
        finally:
            d.quit()

    def test_the_report_shows_the_ins_own_error_and_its_specification(self):
        # 20 minutes of a navigation-grade INS: white 0.002 deg, Gauss-Markov 0.01 deg at 600 s.
        ihdst, ins = simulated("web-ins-error", "--duration-s", "1200", "--seed", "31",
                               "--ins-noise-deg", "0.002,0.002,0.002", "--ins-error-model", "gm:0.01/600")
        flags = ["--ihdst", ihdst, "--ins", ins, "--eop", EOP, "--ins-noise-deg", "0.002,0.002,0.002",
                 "--ins-spec", "heading=0.05,tilt=0.005"]
        estimate = json.loads(cli("estimate", *flags, check=False).stdout)
        path = os.path.join(SCRATCH, "ins-error.html")
        cli("report", *flags, "--out", path, check=False)
        ins_error = estimate["ins_error"]
        self.assertNotEqual(ins_error["model_used"], "none")
        d = browser()
        try:
            d.get("file://" + path)
            wait_for("the report", lambda: d.execute_script("return document.body.getAttribute('data-ready')") == "report")
            rows = d.find_elements("css selector", "#ins-error-body tr")
            self.assertEqual([r.get_attribute("data-axis") for r in rows], ["tilt_north", "tilt_east", "heading"])
            for row, axis in zip(rows, ins_error["navigation_axes"]):
                cells = row.find_elements("tag name", "td")
                self.assertEqual(cells[1].text, "%.2f" % (axis["std_deg"] * 3600))
            spec = d.find_elements("css selector", "#ins-spec-body tr")
            self.assertEqual([r.find_elements("tag name", "td")[3].text for r in spec],
                             ["pass" if r["pass"] else "fail" for r in ins_error["spec_results"]])
            self.assertEqual(d.execute_script("return window.starrefCharts['allan'].numRows()"),
                             len(ins_error["allan_deviation"]["tau_s"]))
            self.assertIn(ins_error["model_used"], d.find_element("id", "ins-error-model").text)
            self.assertIn("INS error model", d.find_element("id", "provenance").text)
            d.execute_script("document.getElementById('ins-error').scrollIntoView()")
            save_screenshot(d, "report-ins-error")
            self.assertEqual(console_errors(d), [])
        finally:
            d.quit()

    def test_the_report_of_a_frozen_logger_names_and_shades_what_was_left_out(self):
        # The INS logger repeats its last row for 20 s from t = 60 s of a 180 s flight.
        ihdst, ins = simulated("web-frozen", "--duration-s", "180", "--seed", "24")
        with open(ins) as f:
            lines = f.readlines()
        first = next(i for i, line in enumerate(lines) if line.startswith("time,")) + 1
        t0, frozen = float(lines[first].split(",")[0]), None
        for i in range(first, len(lines)):
            fields = lines[i].split(",")
            if 60 <= float(fields[0]) - t0 < 80:
                frozen = frozen or fields[1:]
                lines[i] = ",".join([fields[0], *frozen])
        bad = os.path.join(SCRATCH, "frozen-ins.csv")
        with open(bad, "w") as f:
            f.writelines(lines)
        estimate = json.loads(cli("estimate", "--ihdst", ihdst, "--ins", bad, "--eop", EOP).stdout)
        [segment] = estimate["rejected_segments"]
        path = os.path.join(SCRATCH, "frozen.html")
        cli("report", "--ihdst", ihdst, "--ins", bad, "--eop", EOP, "--out", path)
        d = browser()
        try:
            d.get("file://" + path)
            wait_for("the report", lambda: d.execute_script("return document.body.getAttribute('data-ready')") == "report")
            self.assertTrue(d.find_element("id", "rejected").is_displayed())
            [item] = d.find_elements("css selector", "#rejected-segments li")
            self.assertIn("FROZEN INS", item.text.upper().replace("_", " "))
            self.assertIn(f"{segment['epochs']} tracker epochs", item.text)
            self.assertFalse(d.find_element("id", "diagnosis").is_displayed())  # the data fit: nothing to diagnose
            for name in ("errors-before", "errors-after"):
                shaded = d.find_element("css selector", f'[data-chart="{name}"]').get_attribute("data-shaded")
                self.assertEqual(shaded, "1", name)
            save_screenshot(d, "report-frozen")
            self.assertEqual(console_errors(d), [])
        finally:
            d.quit()

    def test_a_long_flight_is_drawn_evenly_spaced_with_exact_statistics(self):
        ihdst, ins = simulated("web-long", "--duration-s", "500", "--seed", "29")  # 12,500 epochs
        path = os.path.join(SCRATCH, "long.html")
        cli("report", "--ihdst", ihdst, "--ins", ins, "--eop", EOP, "--out", path)
        estimate = json.loads(cli("estimate", "--ihdst", ihdst, "--ins", ins, "--eop", EOP).stdout)
        d = browser()
        try:
            d.get("file://" + path)
            wait_for("the report", lambda: d.execute_script("return document.body.getAttribute('data-ready')") == "report")
            self.assertEqual(d.execute_script("return window.starrefCharts['errors-before'].numRows()"), 10000)
            self.assertEqual(float(field(d, "ame_after_deg.roll.rms")["value"]), estimate["ame_after_deg"]["roll"]["rms"])
            self.assertIn("10,000 of 12,500 epochs", d.find_element("id", "points-note").text)
        finally:
            d.quit()


class TheAdviceOnObservability(unittest.TestCase):
    """The motion still missing, named for the profiles that miss one, offline and live."""

    CASES = {
        "yaw-only": ("the common yaw of X and Y", "fly a bank or a pitch manoeuvre"),
        "pitch-only": ("the common pitch of X and Y", "fly a banked turn or a roll manoeuvre"),
        "constant": ("the common rotation of X and Y about every axis",
                     "the attitude hardly changes: fly banked turns and pitch manoeuvres"),
        "aircraft": (None, "none: the motion determines X and Y"),
    }

    def test_each_profile_names_what_is_missing(self):
        for profile, (direction, advice) in self.CASES.items():
            with self.subTest(profile=profile):
                ihdst, ins = simulated("advice-" + profile, "--profile", profile, "--duration-s", "120")
                not_ok = profile != "aircraft"
                summary = json.loads(cli("estimate", "--ihdst", ihdst, "--ins", ins, "--eop", EOP,
                                         exit_code=3 if not_ok else 0).stdout)
                self.assertEqual(summary["observability_advice"], advice)
                if direction:
                    self.assertEqual(summary["weakest_direction"], direction)
                    self.assertGreater(summary["weakest_direction_sigma_deg"], 0.1)  # past OK's bound
                else:
                    self.assertLess(summary["weakest_direction_sigma_deg"], 0.1)
                text = cli("estimate", "--ihdst", ihdst, "--ins", ins, "--eop", EOP, "--format", "text",
                           exit_code=3 if not_ok else 0).stdout
                self.assertIn(f"Least determined: {summary['weakest_direction']}", text)
                self.assertIn(advice, text)

    def test_running_estimates_carry_the_advice(self):
        ihdst, ins = simulated("advice-live", "--profile", "yaw-only", "--duration-s", "60")
        server = Server()
        try:
            r = cli("stream", "--server", server.address, "--ihdst", ihdst, "--ins", ins, "--eop", EOP, exit_code=3)
            running = [json.loads(line) for line in r.stdout.splitlines()[:-1]]
            self.assertTrue(running)
            last = running[-1]
            self.assertEqual(last["weakest_direction"], "the common yaw of X and Y")
            self.assertEqual(last["observability_advice"], "fly a bank or a pitch manoeuvre")
            # The flight time so far and the recent errors, for a live page's charts.
            self.assertEqual(last["last_epoch_utc"][:19], "2019-08-20T20:00:59")
            self.assertLessEqual(len(last["recent_errors"]["time_ns"]), 64)
            self.assertGreater(len(last["recent_errors"]["after_roll_deg"]), 0)
        finally:
            server.stop()


TOKEN = "web-viewer-token-7"


class ATokenServer(unittest.TestCase):
    def test_the_page_asks_for_the_token_and_then_lists(self):
        tokens = tokens_file("web-tokens", {"viewer": ("reader", TOKEN)})
        server = Server("--http-listen", "127.0.0.1:0", "--tokens", tokens)
        port = server.http_port
        d = browser()
        try:
            d.get(f"http://127.0.0.1:{port}/")
            form = wait_for("the token form", lambda: [e for e in d.find_elements("id", "token-form") if e.is_displayed()])
            d.find_element("id", "token-input").send_keys(TOKEN)
            d.find_element("id", "token-save").click()
            wait_for("the list", lambda: "updated" in d.find_element("id", "connection").text)
            self.assertFalse(form[0].is_displayed())
            # The 401 before the token is the server's answer, not a fault of the page.
            errors = [e for e in console_errors(d) if "401" not in e["message"]]
            self.assertEqual(errors, [])
        finally:
            d.quit()
            server.stop()


if __name__ == "__main__":
    shutil.rmtree(ARTIFACTS, ignore_errors=True)
    harness.main()
