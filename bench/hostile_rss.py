#!/usr/bin/python3
"""The server's memory under the hostile inputs of tests/hostile_test.py, in one run:

  hostile_rss.py BUILD_DIR SOURCE_DIR SCRATCH_DIR

The real server (SQLite store, tokens, --http-listen on 127.0.0.1) is warmed up with ordinary
requests; its resident memory then (VmRSS) is the baseline. Each attack runs against it while a
thread samples VmRSS every 10 ms; the table gives each attack's peak and the memory after it,
against the baseline of the same run, and what the server answered.
"""
import os
import socket
import sys
import threading
import time

sys.path.insert(0, os.path.join(sys.argv[2], "tests"))
from harness import Server, tokens_file  # noqa: E402

TOKEN = "bench-token"
MIB = 1 << 20


def rss_mib(pid):
    with open(f"/proc/{pid}/status") as f:
        for line in f:
            if line.startswith("VmRSS:"):
                return int(line.split()[1]) / 1024
    return 0.0


class Sampler:
    def __init__(self, pid):
        self.pid, self.peak, self.running = pid, 0.0, True
        self.thread = threading.Thread(target=self.run, daemon=True)
        self.thread.start()

    def run(self):
        while self.running:
            self.peak = max(self.peak, rss_mib(self.pid))
            time.sleep(0.01)

    def stop(self):
        self.running = False
        self.thread.join()
        return max(self.peak, rss_mib(self.pid))


def status_of(s):
    data = b""
    s.settimeout(30)
    try:
        while b"\r\n" not in data:
            chunk = s.recv(4096)
            if not chunk:
                break
            data += chunk
    except OSError:
        pass
    return data.split(b" ")[1].decode() if data.startswith(b"HTTP/") else "closed"


def send_all(s, pieces):
    try:
        for p in pieces:
            s.sendall(p)
    except OSError:
        pass


def headers_attack(port, total_bytes):
    with socket.create_connection(("127.0.0.1", port)) as s:
        s.sendall(b"GET /healthz HTTP/1.1\r\nHost: x\r\n")
        field = b"X-Filler: " + b"a" * 8192 + b"\r\n"
        send_all(s, (field for _ in range(total_bytes // len(field))))
        return status_of(s)


def four_header_attacks(port):
    answers = []
    threads = [threading.Thread(target=lambda: answers.append(headers_attack(port, 64 * MIB))) for _ in range(4)]
    for t in threads:
        t.start()
    for t in threads:
        t.join()
    return ",".join(sorted(set(answers)))


def chunked_attack(port, total_mib, token):
    authorization = b"Authorization: Bearer " + token.encode() + b"\r\n" if token else b""
    with socket.create_connection(("127.0.0.1", port)) as s:
        s.sendall(b"POST /v1/sessions HTTP/1.1\r\nHost: x\r\n" + authorization +
                  b"Content-Type: application/json\r\nTransfer-Encoding: chunked\r\n\r\n")
        chunk = b"%x\r\n" % MIB + b" " * MIB + b"\r\n"
        send_all(s, (chunk for _ in range(total_mib)))
        return status_of(s)


def unauthenticated_body(port, total_mib):
    with socket.create_connection(("127.0.0.1", port)) as s:
        s.sendall(b"POST /v1/convert-reference HTTP/1.1\r\nHost: x\r\nContent-Type: application/json\r\n"
                  b"Content-Length: %d\r\n\r\n" % (total_mib * MIB))
        send_all(s, (b" " * MIB for _ in range(total_mib)))
        return status_of(s)


def wrong_tokens(port, n):
    seen = set()
    with socket.create_connection(("127.0.0.1", port)) as s:
        for i in range(n):
            s.sendall(b"GET /v1/sessions HTTP/1.1\r\nHost: x\r\nAuthorization: Bearer guess-%d\r\n\r\n" % i)
            head = b""
            while b"\r\n\r\n" not in head:
                head += s.recv(4096)
            status = head.split(b" ")[1].decode()
            length = int(next(l.split(b":")[1] for l in head.split(b"\r\n") if l.lower().startswith(b"content-length")))
            rest = head.split(b"\r\n\r\n", 1)[1]
            while len(rest) < length:
                rest += s.recv(4096)
            seen.add(status)
    return ",".join(sorted(seen))


def slow_clients(port, n, seconds):
    socks = [socket.create_connection(("127.0.0.1", port)) for _ in range(n)]
    end = time.monotonic() + seconds
    while time.monotonic() < end:
        for s in socks:
            try:
                s.send(b"X")
            except OSError:
                pass
        time.sleep(0.1)
    for s in socks:
        s.close()
    return f"{n} held"


def main():
    tokens = tokens_file("rss-tokens", {"station": ("writer", TOKEN)})
    server = Server("--http-listen", "127.0.0.1:0", "--tokens", tokens)
    port, pid = server.http_port, server.proc.pid
    try:
        for _ in range(20):
            headers_attack(port, 0)
        wrong_tokens(port, 1)
        time.sleep(0.5)
        baseline = rss_mib(pid)
        attacks = [
            ("50 MB of 8 KiB header fields to /healthz", lambda: headers_attack(port, 50_000_000)),
            ("4 connections of 64 MiB of header fields at once", lambda: four_header_attacks(port)),
            ("the same again", lambda: four_header_attacks(port)),
            ("250 MiB chunked body without a token", lambda: chunked_attack(port, 250, None)),
            ("250 MiB chunked body with a writer's token (--http-max-body-mb 64)",
             lambda: chunked_attack(port, 250, TOKEN)),
            ("100 MiB body without a token to /v1/convert-reference", lambda: unauthenticated_body(port, 100)),
            ("2,000 wrong tokens on one connection", lambda: wrong_tokens(port, 2000)),
            ("200 connections dripping their headers for 5 s", lambda: slow_clients(port, 200, 5)),
        ]
        print(f"starref-server RSS after warm-up (the baseline): {baseline:.1f} MiB")
        print("| attack | answer | peak RSS, MiB | peak - baseline | RSS after, MiB |")
        print("|---|---|---:|---:|---:|")
        for name, attack in attacks:
            sampler = Sampler(pid)
            answer = attack()
            time.sleep(0.3)
            peak = sampler.stop()
            after = rss_mib(pid)
            print(f"| {name} | {answer} | {peak:.1f} | {peak - baseline:+.1f} | {after:.1f} |", flush=True)
    finally:
        server.stop()


if __name__ == "__main__":
    main()
