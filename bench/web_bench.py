#!/usr/bin/python3
"""The pages under load, in one run on this machine (headless Chromium, the real server):

  web_bench.py BUILD_DIR SOURCE_DIR SCRATCH_DIR [VIEWERS] [LONG_FLIGHT_DIR]

1. VIEWERS (default 50) server-sent-event clients and 5 windows of one headless Chromium on one
   live session's page (a browser opens at most six connections to one server), fed a batch
   every 100 ms over HTTP (AppendBatch, an estimate each): the delay from each batch's ack to each
   client's event and to each page showing its estimate (p50, p99, max), beside the same with
   one client and one page (the baseline), and the server's CPU meanwhile.
2. The report of a long flight (LONG_FLIGHT_DIR/ihdst.csv and ins.csv; scripts/bench makes a
   10-hour one): `starref report` offline, then the time for the file to open in the browser
   until it is drawn, beside the report of a 5-minute flight opened the same way (the baseline).
"""
import http.client
import json
import os
import statistics
import subprocess
import sys
import threading
import time

sys.path.insert(0, os.path.join(sys.argv[2], "tests"))
from google.protobuf import json_format  # noqa: E402
from harness import EOP, SCRATCH, STARREF, Server, cli, free_port, read_batches, simulated  # noqa: E402
from web_test import browser, wait_for  # noqa: E402

VIEWERS = int(sys.argv[4]) if len(sys.argv) > 4 else 50
LONG = sys.argv[5] if len(sys.argv) > 5 else None
BATCH_EVERY_S = 0.1
FEED_S = 30


def cpu_seconds(pid):
    with open(f"/proc/{pid}/stat") as f:
        fields = f.read().rsplit(")", 1)[1].split()
    return (int(fields[11]) + int(fields[12])) / os.sysconf("SC_CLK_TCK")


def post(port, path, body):
    conn = http.client.HTTPConnection("127.0.0.1", port, timeout=60)
    conn.request("POST", path, body=json.dumps(body), headers={"Content-Type": "application/json"})
    r = conn.getresponse()
    answer = json.loads(r.read())
    conn.close()
    if r.status != 200:
        raise RuntimeError(f"{path}: {r.status} {answer}")
    return answer


def sse_viewer(port, sid, received, stop):
    """An EventSource-like client: each event's highest_sequence and when it arrived (ms)."""
    conn = http.client.HTTPConnection("127.0.0.1", port, timeout=120)
    conn.request("GET", f"/v1/sessions/{sid}/watch", headers={"Accept": "text/event-stream"})
    r = conn.getresponse()
    while not stop.is_set():
        line = r.fp.readline()
        if not line:
            break
        if line.startswith(b"data: "):
            received.append((int(json.loads(line[6:])["highest_sequence"]), time.time() * 1000))
    conn.close()


def percentiles(delays):
    delays = sorted(delays)
    return statistics.median(delays), delays[int(0.99 * (len(delays) - 1))], delays[-1]


def live_viewers(clients, tabs, batches):
    """`clients` server-sent-event readers and `tabs` browser tabs (a browser opens at most six
    connections to one server, and each live page holds one) on one live session."""
    port = free_port()
    server = Server("--http-listen", f"127.0.0.1:{port}", "--http-max-watchers", str(clients + tabs + 8),
                    "--max-watches-per-principal", "0", "--http-max-requests-per-principal", "0")
    sid = post(port, "/v1/sessions", {"config": {"flight_id": f"bench-{clients}"}})["session"]["session_id"]
    d = browser()
    url = f"http://127.0.0.1:{port}/sessions/{sid}"
    for i in range(tabs):
        if i:
            d.switch_to.new_window("window")  # a window of its own: visible, as on a ground-station screen
        d.get(url)
        wait_for("live mode", lambda: d.execute_script("return document.body.classList.contains('live')"))
    stop = threading.Event()
    received = [[] for _ in range(clients)]
    readers = [threading.Thread(target=sse_viewer, args=(port, sid, received[i], stop), daemon=True)
               for i in range(clients)]
    for t in readers:
        t.start()
    time.sleep(1)
    acked = {}
    cpu_before, wall_before = cpu_seconds(server.proc.pid), time.monotonic()
    sent = 0
    for b in batches:
        start = time.monotonic()
        if start - wall_before > FEED_S:
            break
        post(port, f"/v1/sessions/{sid}/batches", {"batch": json_format.MessageToDict(b, preserving_proto_field_name=True)})
        acked[b.sequence] = time.time() * 1000
        sent += 1
        time.sleep(max(0.0, BATCH_EVERY_S - (time.monotonic() - start)))
    time.sleep(2)
    cpu = (cpu_seconds(server.proc.pid) - cpu_before) / (time.monotonic() - wall_before)
    shown = []
    for h in d.window_handles:
        d.switch_to.window(h)
        shown += [t - acked[seq] for seq, t in d.execute_script("return window.starrefShown") if seq in acked]
    d.quit()
    stop.set()
    server.stop()
    events = [t - acked[seq] for r in received for seq, t in r if seq in acked]
    return {"clients": clients, "tabs": tabs, "batches": sent, "events": len(events), "shown": len(shown),
            "sse": percentiles(events), "page": percentiles(shown), "server_cores": cpu}


def open_report(path):
    d = browser()
    d.get("about:blank")  # the browser started: what is timed is the page
    start = time.monotonic()
    d.get("file://" + path)
    wait_for("the report", lambda: d.execute_script("return document.body.getAttribute('data-ready')") == "report",
             timeout=120, every=0.02)
    seconds = time.monotonic() - start
    rows = d.execute_script("return window.starrefCharts['errors-after'].numRows()")
    in_page_ms = int(d.execute_script("return document.body.getAttribute('data-ready-ms')"))
    d.quit()
    return seconds, rows, in_page_ms


def report_of(ihdst, ins, name):
    path = os.path.join(SCRATCH, name + ".html")
    start = time.monotonic()
    r = subprocess.run([STARREF, "report", "--ihdst", ihdst, "--ins", ins, "--eop", EOP, "--out", path],
                       capture_output=True, text=True)
    if r.returncode not in (0, 3):
        raise RuntimeError(r.stderr)
    written = time.monotonic() - start
    opened, rows, in_page_ms = open_report(path)
    return written, os.path.getsize(path), opened, rows, in_page_ms


def main():
    ihdst, ins = simulated("bench-web", "--duration-s", "600", "--seed", "41")
    batches = read_batches(ihdst, ins, per_batch=25)  # one second of flight each
    base = live_viewers(1, 1, batches)
    many = live_viewers(VIEWERS, 5, batches)
    for r in (base, many):
        print(f"{r['clients']} event-stream client(s) and {r['tabs']} page(s), {r['batches']} batches (one every "
              f"{BATCH_EVERY_S * 1000:.0f} ms, an estimate each): ack -> event p50/p99/max "
              f"{r['sse'][0]:.0f}/{r['sse'][1]:.0f}/{r['sse'][2]:.0f} ms over {r['events']} events; ack -> shown in "
              f"the page {r['page'][0]:.0f}/{r['page'][1]:.0f}/{r['page'][2]:.0f} ms over {r['shown']}; server "
              f"{r['server_cores']:.2f} cores")
    print(f"p99 ack -> event with {VIEWERS} clients / with 1: {many['sse'][1] / base['sse'][1]:.2f}; "
          f"ack -> shown: {many['page'][1] / base['page'][1]:.2f} (target: p99 <= 1000 ms)")

    short = report_of(*simulated("bench-web-short", "--duration-s", "300", "--seed", "43"), "short")
    print(f"5-minute flight: report written in {short[0]:.1f} s, {short[1] / 1e6:.2f} MB, opened and drawn in "
          f"{short[2]:.2f} s ({short[3]} points; drawn {short[4]} ms after the navigation began)")
    if LONG:
        long = report_of(os.path.join(LONG, "ihdst.csv"), os.path.join(LONG, "ins.csv"), "long")
        print(f"long flight: report written in {long[0]:.1f} s, {long[1] / 1e6:.2f} MB, opened and drawn in "
              f"{long[2]:.2f} s (target <= 3 s; {long[3]} points; drawn {long[4]} ms after the navigation began); "
              f"{long[2] / short[2]:.2f}x the 5-minute one")


if __name__ == "__main__":
    main()
