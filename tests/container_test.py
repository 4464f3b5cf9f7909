#!/usr/bin/python3
"""Containers: the starref-server image built here and run with podman, and the compose
deployment (two replicas on PostgreSQL behind nginx, TLS and tokens from secrets).

  container_test.py BUILD_DIR SOURCE_DIR SCRATCH_DIR

Needs root (podman's and buildah's storage). `make container` builds the image; the containers use
the host's network on 127.0.0.1 and a free port, and are removed afterwards with their volumes.
"""
import hashlib
import http.client
import json
import os
import re
import shutil
import ssl
import subprocess
import time
import unittest

import harness
from harness import BUILD, EOP, SCRATCH, SOURCE, cli, flight, free_port, without_ids

with open(os.path.join(SOURCE, "CMakeLists.txt")) as f:
    VERSION = re.search(r"project\(starref VERSION ([0-9.]+)", f.read()).group(1)  # as the Makefile reads it
IMAGE = f"starref-server:{VERSION}"


def podman(*args, check=True, timeout=300):
    r = subprocess.run(["podman", *args], capture_output=True, text=True, timeout=timeout)
    if check and r.returncode != 0:
        raise AssertionError(f"podman {' '.join(args)}: {r.stderr}")
    return r


def wait_serving(address, *flags, within=60):
    deadline = time.monotonic() + within
    while True:
        r = cli("health", "--server", address, "--call-deadline-s", "2", *flags, check=False)
        if r.returncode == 0 and r.stdout == "SERVING\n":
            return
        if time.monotonic() > deadline:
            raise AssertionError(f"{address} never became SERVING: {r.stdout} {r.stderr}")
        time.sleep(0.5)


def setUpModule():
    """`make container`, as an operator runs it: both test classes use the image."""
    assert os.geteuid() == 0, "the container test needs root (podman and buildah storage)"
    start = time.monotonic()
    r = subprocess.run(["make", "-s", "-C", SOURCE, "container", f"BUILD_DIR={BUILD}"], capture_output=True,
                       text=True, timeout=1500)
    if r.returncode != 0:
        raise AssertionError(f"make container failed:\n{r.stdout}\n{r.stderr}")
    print(f"\nmake container: {time.monotonic() - start:.0f} s; {r.stdout.strip()}")


class Image(unittest.TestCase):
    @classmethod
    def setUpClass(cls):
        cls.volume = f"starref-test-{os.getpid()}"
        cls.names = []

    @classmethod
    def tearDownClass(cls):
        for name in cls.names:
            podman("rm", "-f", "-t", "0", name, check=False)
        podman("volume", "rm", "-f", cls.volume, check=False)

    def run_server(self, port):
        name = f"starref-test-{os.getpid()}-{len(self.names)}"
        self.names.append(name)
        # Configured through the environment (FLAGS_listen), which the health check reads too.
        podman("run", "-d", "--name", name, "--network=host", "-v", f"{self.volume}:/data",
               "-e", f"FLAGS_listen=127.0.0.1:{port}", IMAGE)
        return name

    def test_the_image_serves_keeps_its_data_and_stops_in_time(self):
        ihdst, ins = flight("figure8")
        offline = json.loads(cli("estimate", "--ihdst", ihdst, "--ins", ins, "--eop", EOP).stdout)
        port = free_port()
        address = f"127.0.0.1:{port}"
        first = self.run_server(port)
        wait_serving(address)
        # The image's own HEALTHCHECK (starref health inside the container) passes.
        self.assertEqual(podman("healthcheck", "run", first, check=False).returncode, 0)
        inspect = json.loads(podman("inspect", first).stdout)[0]
        self.assertEqual(inspect["Config"]["User"], "10001:10001")  # not root
        summary = json.loads(cli("submit", "--server", address, "--ihdst", ihdst, "--ins", ins, "--eop", EOP).stdout)
        self.assertEqual(without_ids(summary), offline)

        start = time.monotonic()
        podman("stop", "-t", "10", first)
        stopped = time.monotonic() - start
        # podman kills at 10 s: well inside it (and exit code 0 below) is the drain, not the kill.
        self.assertLess(stopped, 7.0)
        state = json.loads(podman("inspect", first).stdout)[0]["State"]
        self.assertEqual(state["ExitCode"], 0)  # a graceful drain, not the kill after the timeout

        # A new container on the same volume has the session.
        second = self.run_server(port)
        wait_serving(address)
        again = json.loads(cli("summary", "--server", address, "--session", summary["session_id"]).stdout)
        self.assertEqual(again, summary)
        podman("stop", "-t", "10", second)
        print(f"podman stop: {stopped:.2f} s")


class Compose(unittest.TestCase):
    """deploy/compose.yaml as an operator runs it (deploy/README.md), with its secrets made here."""

    def setUp(self):
        self.secrets = os.path.join(SCRATCH, "secrets")
        shutil.rmtree(self.secrets, ignore_errors=True)
        os.makedirs(self.secrets)

        def openssl(*args):
            subprocess.run(["openssl", *args], check=True, capture_output=True, cwd=self.secrets)
        ec = ["-newkey", "ec", "-pkeyopt", "ec_paramgen_curve:prime256v1", "-nodes"]
        openssl("req", "-x509", *ec, "-days", "2", "-keyout", "ca.key", "-out", "ca.crt", "-subj", "/CN=starref CA")
        openssl("req", *ec, "-keyout", "tls.key", "-out", "tls.csr", "-subj", "/CN=starref")
        with open(os.path.join(self.secrets, "ext.cnf"), "w") as f:
            f.write("subjectAltName=DNS:starref,DNS:localhost,IP:127.0.0.1\nextendedKeyUsage=serverAuth\n")
        openssl("x509", "-req", "-in", "tls.csr", "-CA", "ca.crt", "-CAkey", "ca.key", "-CAcreateserial", "-days", "2",
                "-extfile", "ext.cnf", "-out", "tls.crt")
        token = os.urandom(24).hex()
        self.token_file = os.path.join(SCRATCH, "compose.token")
        with open(self.token_file, "w") as f:
            f.write(token)
        with open(os.path.join(self.secrets, "tokens"), "w") as f:
            f.write(f"ground-station writer {hashlib.sha256(token.encode()).hexdigest()}\n")
        password = os.urandom(16).hex()
        with open(os.path.join(self.secrets, "pg_password"), "w") as f:
            f.write(password)
        with open(os.path.join(self.secrets, "pgpass"), "w") as f:
            f.write(f"postgres:5432:starref:starref:{password}\n")
        os.chown(os.path.join(self.secrets, "pgpass"), 10001, 10001)
        os.chmod(os.path.join(self.secrets, "pgpass"), 0o600)
        os.chown(os.path.join(self.secrets, "tls.key"), 0, 10001)
        os.chmod(os.path.join(self.secrets, "tls.key"), 0o640)
        self.port = free_port()
        self.http_port = free_port()
        self.project = f"starref-test-{os.getpid()}"
        self.env = dict(os.environ, STARREF_SECRETS=self.secrets, STARREF_PORT=str(self.port),
                        STARREF_HTTP_PORT=str(self.http_port), STARREF_VERSION=VERSION)

    def compose(self, *args, timeout=900):
        r = subprocess.run(["podman-compose", "-p", self.project, "-f", os.path.join(SOURCE, "deploy", "compose.yaml"),
                            *args], capture_output=True, text=True, env=self.env, timeout=timeout)
        if r.returncode != 0:
            raise AssertionError(f"podman-compose {' '.join(args)}: {r.stdout[-3000:]}\n{r.stderr[-3000:]}")
        return r

    def tearDown(self):
        subprocess.run(["podman-compose", "-p", self.project, "-f", os.path.join(SOURCE, "deploy", "compose.yaml"),
                        "down", "-v"], capture_output=True, env=self.env, timeout=300)

    def test_two_replicas_on_postgres_behind_nginx_serve_a_submit(self):
        start = time.monotonic()
        self.compose("up", "-d")
        address = f"localhost:{self.port}"
        ca = os.path.join(self.secrets, "ca.crt")
        wait_serving(address, "--ca", ca, within=120)
        print(f"\ncompose up to SERVING: {time.monotonic() - start:.0f} s")
        ihdst, ins = flight("figure8")
        offline = json.loads(cli("estimate", "--ihdst", ihdst, "--ins", ins, "--eop", EOP).stdout)
        for _ in range(2):  # nginx spreads the calls over both replicas
            r = cli("submit", "--server", address, "--ca", ca, "--token-file", self.token_file, "--ihdst", ihdst,
                    "--ins", ins, "--eop", EOP, "--retry-for", "30")
            self.assertEqual(without_ids(json.loads(r.stdout)), offline)
        # Without the token the deployment refuses.
        r = cli("sessions", "list", "--server", address, "--ca", ca, check=False)
        self.assertNotEqual(r.returncode, 0)
        self.assertIn("UNAUTHENTICATED", r.stderr)
        # The HTTP/JSON API through nginx over HTTPS: the sessions just made, with the token.
        context = ssl.create_default_context(cafile=ca)
        with open(self.token_file) as f:
            token = f.read().strip()
        conn = http.client.HTTPSConnection("localhost", self.http_port, context=context, timeout=30)
        conn.request("GET", "/v1/sessions", headers={"Authorization": "Bearer " + token})
        r = conn.getresponse()
        self.assertEqual(r.status, 200)
        self.assertGreaterEqual(len(json.loads(r.read())["sessions"]), 2)
        conn.request("GET", "/readyz")
        r = conn.getresponse()
        self.assertEqual((r.status, json.loads(r.read())), (200, {"status": "READY"}))
        # The pages are in the image: the dashboard and the chart library, from the image's files.
        for path, kind, mark in (("/", "text/html", b'class="sessions"'), ("/web/lib/dygraph.min.js",
                                                                          "text/javascript", b"Dygraph")):
            conn.request("GET", path)
            r = conn.getresponse()
            body = r.read()
            self.assertEqual(r.status, 200, path)
            self.assertTrue(r.getheader("Content-Type", "").startswith(kind), path)
            self.assertIn(mark, body, path)
        conn.close()


if __name__ == "__main__":
    harness.main()
