#!/usr/bin/python3
"""Scale-out figures, all in one run on this machine:

  replica_bench.py BUILD_DIR SOURCE_DIR SCRATCH_DIR [FLIGHTS]

1. Aggregate ingest of FLIGHTS (default 16) concurrent flights, through nginx, in front of one and
   of two starref-server replicas on a private PostgreSQL (bench/replica_ingest); the one-replica
   figure is the baseline of the ratio.
2. Takeover: a live `starref stream` through nginx, kill -9 of the replica that writes it, and the
   time until the other replica has stored a new batch, for leases of 5 s (the default) and 2 s.
"""
import os
import statistics
import subprocess
import sys
import time

sys.path.insert(0, os.path.join(sys.argv[2], "tests"))
from harness import BUILD, EOP, SCRATCH, STARREF, Postgres, Server, flight  # noqa: E402
from scaleout_test import Nginx  # noqa: E402

FLIGHTS = int(sys.argv[4]) if len(sys.argv) > 4 else 16
DRIVER = os.path.join(BUILD, "bench", "replica_ingest")


def replicas(pg, n, lease_s=5):
    return [Server("--store", pg.uri, "--replica-id", f"r{i}", "--lease-s", str(lease_s)) for i in range(n)]


def ingest(n):
    pg = Postgres()
    servers = replicas(pg, n)
    nginx = Nginx([s.port for s in servers] * (2 // n))  # the same upstream twice for one replica
    out = subprocess.run([DRIVER, nginx.address, str(FLIGHTS)], capture_output=True, text=True, check=True)
    nginx.stop()
    for s in servers:
        s.stop()
    pg.stop()
    fields = out.stdout.split()
    if out.stderr:
        print(out.stderr.strip())
    return float(fields[fields.index("samples/s") + 1]), out.stdout.strip()


def takeover(lease_s):
    pg = Postgres()
    servers = dict(zip(("r0", "r1"), replicas(pg, 2, lease_s)))
    nginx = Nginx([s.port for s in servers.values()])
    ihdst, ins = flight("figure8")
    client = subprocess.Popen([STARREF, "stream", "--server", nginx.address, "--ihdst", ihdst, "--ins", ins, "--eop",
                               EOP, "--rate", "30", "--retry-for", "60"], stdout=subprocess.DEVNULL,
                              stderr=subprocess.DEVNULL)

    def stored():
        return int(pg.query("SELECT count(*) FROM starref_batches")[0][0])

    def holder():
        rows = pg.query("SELECT holder FROM starref_leases")
        return rows[0][0] if rows else None
    while holder() is None or stored() < 20:
        time.sleep(0.02)
    victim = holder()
    before = stored()
    killed = time.monotonic()
    servers[victim].kill()
    while not (holder() not in (None, victim) and stored() > before):
        time.sleep(0.01)
    took = time.monotonic() - killed
    client.wait(timeout=120)
    nginx.stop()
    for s in servers.values():
        if s.proc.poll() is None:
            s.stop()
    pg.stop()
    return took


def main():
    one, one_line = ingest(1)
    two, two_line = ingest(2)
    print(f"ingest, {FLIGHTS} concurrent flights of 300 s at 100 samples a batch, through nginx:")
    print(f"  1 replica : {one_line}")
    print(f"  2 replicas: {two_line}")
    print(f"  2 replicas / 1 replica: {two / one:.2f}")
    for lease_s in (5, 2):
        runs = [takeover(lease_s) for _ in range(3)]
        print(f"takeover after kill -9 with --lease-s {lease_s}: median {statistics.median(runs):.2f} s "
              f"(runs: {', '.join(f'{r:.2f}' for r in runs)})")


if __name__ == "__main__":
    main()
