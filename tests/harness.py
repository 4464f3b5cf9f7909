"""Shared by the integration tests: stubs generated from the proto, the real server as a process,
the real client, and the bundled flights.

Imported by scripts called as  SCRIPT BUILD_DIR SOURCE_DIR SCRATCH_DIR [unittest args].
"""
import atexit
import csv
import gzip
import hashlib
import os
import re
import shutil
import signal
import subprocess
import sys
import tempfile
import threading
import unittest

BUILD, SOURCE, SCRATCH = sys.argv[1:4]
STARREF = os.path.join(BUILD, "bin", "starref")
SERVER = os.path.join(BUILD, "bin", "starref-server")
DATA = os.path.join(SOURCE, "tests", "data")
EOP = os.path.join(DATA, "eop", "eopc04_IAU2000.2015-2022")

os.makedirs(os.path.join(SCRATCH, "py"), exist_ok=True)
# This run's server logs and data only: an earlier run's are removed here (a failed run keeps its
# own until the next), and a passing run removes its data directories when it ends.
shutil.rmtree(os.path.join(SCRATCH, "server-logs"), ignore_errors=True)
for _old in os.listdir(SCRATCH):
    if _old.startswith(("data-", "pg-")):
        shutil.rmtree(os.path.join(SCRATCH, _old), ignore_errors=True)
_made_dirs = []  # the data-/pg- directories of this run
_passed = False


@atexit.register
def _remove_data_of_a_passing_run():
    """Registered first, so it runs last: after the servers are killed and PostgreSQL stopped."""
    if _passed:
        for d in _made_dirs:
            shutil.rmtree(d, ignore_errors=True)


os.makedirs(os.path.join(SCRATCH, "server-logs"))
subprocess.run(["/usr/bin/protoc", "-I", os.path.join(SOURCE, "proto"), "--python_out", os.path.join(SCRATCH, "py"),
                "--grpc_python_out", os.path.join(SCRATCH, "py"),
                "--plugin=protoc-gen-grpc_python=/usr/bin/grpc_python_plugin",
                os.path.join(SOURCE, "proto", "starref", "v1", "starref.proto")], check=True)
sys.path.insert(0, os.path.join(SCRATCH, "py"))
import grpc  # noqa: E402
from starref.v1 import starref_pb2 as pb  # noqa: E402
from starref.v1 import starref_pb2_grpc as pb_grpc  # noqa: E402


def flight(name):
    out = os.path.join(SCRATCH, "flights", name)
    if not os.path.exists(os.path.join(out, "ins.csv")):
        os.makedirs(out, exist_ok=True)
        for f in ("ihdst.csv", "ins.csv"):
            with gzip.open(os.path.join(DATA, "flights", name, f + ".gz"), "rb") as src, open(os.path.join(out, f), "wb") as dst:
                shutil.copyfileobj(src, dst)
    return os.path.join(out, "ihdst.csv"), os.path.join(out, "ins.csv")


def simulated(name, *args):
    out = os.path.join(SCRATCH, "sim", name)
    subprocess.run([STARREF, "simulate", "--out", out, "--eop", EOP, *args], check=True, capture_output=True)
    return os.path.join(out, "ihdst.csv"), os.path.join(out, "ins.csv")


_started = []
_servers = []  # every Server of this process, in the order started: a failing test shows their logs


@atexit.register
def _kill_leftovers():
    """A failed test leaves no server behind (it would hold the test's output pipe open)."""
    for proc in _started:
        if proc.poll() is None:
            proc.kill()


class Server:
    """starref-server on 127.0.0.1. `data` reuses a data directory (a restart); `port` 0 picks one."""

    def __init__(self, *extra, data=None, port=0, wait=True):
        # A fresh directory each time (id(self) would be reused once an old Server is collected).
        if data is None:
            data = tempfile.mkdtemp(prefix="data-", dir=SCRATCH)
            _made_dirs.append(data)
        self.data = data
        self.log = []
        self.proc = subprocess.Popen([SERVER, "--listen", "127.0.0.1:%d" % port, "--data-dir", self.data, "--eop", EOP,
                                      *extra], stderr=subprocess.PIPE, text=True)
        _started.append(self.proc)
        _servers.append(self)
        # The whole log in a file too, kept in the scratch folder after the run.
        self.log_path = os.path.join(SCRATCH, "server-logs", f"{len(_servers):03d}-pid{self.proc.pid}.log")
        self._log_file = open(self.log_path, "w")
        self.address = None
        self.http_port = None  # with --http-listen: the port it bound (":0" lets the kernel choose)
        if not wait:
            return
        for line in self.proc.stderr:
            self._keep(line)
            h = re.search(r"HTTP on [0-9.]+:(\d+)", line)
            if h:
                self.http_port = int(h.group(1))
            m = re.search(r"listening on ([0-9.]+:\d+)", line)
            if m:
                self.address = m.group(1)
                break
        if self.address is None:
            self.proc.kill()
            self.proc.wait()
            raise RuntimeError("server did not start: " + "".join(self.log))
        # Keep reading stderr so that the server never blocks on a full pipe.
        self.reader = threading.Thread(target=lambda: [self._keep(line) for line in self.proc.stderr], daemon=True)
        self.reader.start()
        self.channel = grpc.insecure_channel(self.address)
        self.stub = pb_grpc.StarrefServiceStub(self.channel)

    def _keep(self, line):
        self.log.append(line)
        self._log_file.write(line)
        self._log_file.flush()

    @property
    def port(self):
        return int(self.address.rsplit(":", 1)[1])

    def failure(self, timeout=30):
        """For a server expected to refuse to start: its exit code and what it printed."""
        with self.proc.stderr:
            out = self.proc.stderr.read()
        return self.proc.wait(timeout=timeout), out

    def stop(self):
        self.channel.close()
        self.proc.terminate()
        code = self.proc.wait(timeout=30)
        self.reader.join(timeout=5)
        self.proc.stderr.close()
        return code

    def kill(self):
        self.channel.close()
        self.proc.send_signal(signal.SIGKILL)
        self.proc.wait(timeout=30)
        self.reader.join(timeout=5)
        self.proc.stderr.close()


class _ShowsServerLogs(unittest.TextTestResult):
    """A failing or erring test prints the logs of the servers it started and of those still running."""

    def startTest(self, test):
        self._first_server = len(_servers)
        super().startTest(test)

    def _show_logs(self):
        first = getattr(self, "_first_server", 0)
        for i, s in enumerate(_servers):
            if i < first and s.proc.poll() is not None:
                continue
            tail = s.log[-60:]
            self.stream.write(f"\n--- starref-server pid {s.proc.pid} (exit {s.proc.poll()}), last {len(tail)} of "
                              f"{len(s.log)} lines; the whole log: {s.log_path}\n{''.join(tail)}--- end of log\n")
        self.stream.flush()

    def addFailure(self, test, err):
        super().addFailure(test, err)
        self._show_logs()

    def addError(self, test, err):
        super().addError(test, err)
        self._show_logs()


def main():
    """unittest.main for a script called as SCRIPT BUILD_DIR SOURCE_DIR SCRATCH_DIR [unittest args]."""
    global _passed
    program = unittest.main(argv=[sys.argv[0], *sys.argv[4:]], exit=False,
                            testRunner=unittest.TextTestRunner(resultclass=_ShowsServerLogs, verbosity=2))
    _passed = program.result.wasSuccessful()
    sys.exit(0 if _passed else 1)


class OneServer(unittest.TestCase):
    """One server (SQLite store) shared by the tests of a class: self.server, self.stub."""

    @classmethod
    def setUpClass(cls):
        cls.server = Server()
        cls.stub = cls.server.stub

    @classmethod
    def tearDownClass(cls):
        cls.server.stop()


def free_port():
    import socket
    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        return s.getsockname()[1]


class Postgres:
    """A private PostgreSQL with database `starref`, started by tests/postgres_fixture (the same
    one the C++ store tests use) in a fresh directory, on 127.0.0.1 and a free port."""

    FIXTURE = os.path.join(SOURCE, "tests", "postgres_fixture")

    def __init__(self):
        parent = tempfile.mkdtemp(prefix="pg-", dir=SCRATCH)
        _made_dirs.append(parent)
        self.dir = os.path.join(parent, "pg")
        subprocess.run([self.FIXTURE, "start", self.dir], check=True, capture_output=True)
        atexit.register(self.stop)
        with open(os.path.join(self.dir, "uri")) as f:
            self.base = f.read().strip()  # postgres://starref@127.0.0.1:PORT/
        self.uri = self.base + "starref"
        self.psql("postgres", "CREATE DATABASE starref")

    def psql(self, db, sql):
        """Rows of `sql` as lists of strings."""
        r = subprocess.run(["psql", "-X", "-q", "-A", "-t", "-F", "\t", "-v", "ON_ERROR_STOP=1", "-c", sql,
                            self.base + db], capture_output=True, text=True, check=True)
        return [line.split("\t") for line in r.stdout.splitlines() if line]

    def query(self, sql):
        return self.psql("starref", sql)

    def stop(self):
        subprocess.run([self.FIXTURE, "stop", self.dir], capture_output=True)


def cli(*args, check=True, exit_code=0):
    """`exit_code` 3: an assessment whose verdict is not OK (yaw-only, say), printed all the same."""
    r = subprocess.run([STARREF, *args], capture_output=True, text=True, timeout=300)
    if check and r.returncode != exit_code:
        raise AssertionError(f"starref {args[0]} exited {r.returncode}, not {exit_code}: {r.stderr}")
    return r


def tokens_file(name, principals):
    """A --tokens file in SCRATCH for {principal: (role, token)}, holding the tokens' SHA-256: its path."""
    path = os.path.join(SCRATCH, name)
    with open(path, "w") as f:
        for principal, (role, token) in principals.items():
            f.write(f"{principal} {role} {hashlib.sha256(token.encode()).hexdigest()}\n")
    return path


def without_ids(summary):
    return {k: v for k, v in summary.items() if k not in ("session_id", "flight_id")}


def csv_rows(path):
    """A sample CSV's rows as dicts ('#' comment lines skipped)."""
    with open(path) as f:
        return list(csv.DictReader(line for line in f if not line.startswith("#")))


def ns(text):
    """Exact decimal seconds → nanoseconds, as the C++ reader does."""
    whole, _, frac = text.partition(".")
    return int(whole) * 1_000_000_000 + int((frac + "000000000")[:9])


def read_batches(ihdst_path, ins_path, per_batch=500):
    """The files as packed-column batches (what any client in any language would build)."""
    ihdst, ins = csv_rows(ihdst_path), csv_rows(ins_path)
    batches, seq = [], 0
    for start in range(0, max(len(ihdst), len(ins) // 4 + 1), per_batch):
        seq += 1
        b = pb.SampleBatch(sequence=seq)
        for r in ihdst[start:start + per_batch]:
            b.ihdst.time_ns.append(ns(r["time"]))
            b.ihdst.q_is_w.append(float(r["qw"])); b.ihdst.q_is_x.append(float(r["qx"]))
            b.ihdst.q_is_y.append(float(r["qy"])); b.ihdst.q_is_z.append(float(r["qz"]))
        for r in ins[start * 4:(start + per_batch) * 4]:
            b.ins.time_ns.append(ns(r["time"]))
            b.ins.lat_deg.append(float(r["lat_deg"])); b.ins.lon_deg.append(float(r["lon_deg"]))
            b.ins.alt_m.append(float(r["alt_m"]))
            b.ins.roll_deg.append(float(r["roll_deg"])); b.ins.pitch_deg.append(float(r["pitch_deg"]))
            b.ins.yaw_deg.append(float(r["yaw_deg"]))
        batches.append(b)
    return batches


def stream(stub, session_id, batches, references=False):
    def requests():
        yield pb.StreamSamplesRequest(open=pb.StreamOpen(session_id=session_id, send_references=references))
        for b in batches:
            yield pb.StreamSamplesRequest(batch=b)
    return list(stub.StreamSamples(requests(), timeout=120))


