"""A TCP proxy on 127.0.0.1 in front of a server on loopback, for tests of what a link does to a
client: a one-way delay on every byte (a satellite link's round trip), or a hook that sees the
server's bytes before the client does and may cut the connection there.

    proxy = LoopbackProxy(("127.0.0.1", server_port), one_way_delay_s=0.4)  # 800 ms round trip
    ... connect the client to proxy.address ...
    proxy.close()

The server may be killed and restarted on the same port: each new connection to the proxy opens
its own connection to the target, and one the target refuses is closed at once.
"""
import collections
import socket
import threading
import time


class LoopbackProxy:
    def __init__(self, target, one_way_delay_s=0.0, server_bytes=None):
        """`server_bytes(connection_number, data)` returns False to drop `data` and close that connection."""
        self.target, self.delay_s, self.server_bytes = target, one_way_delay_s, server_bytes
        self.connections = 0
        self._listener = socket.socket()
        self._listener.setsockopt(socket.SOL_SOCKET, socket.SO_REUSEADDR, 1)
        self._listener.bind(("127.0.0.1", 0))
        self._listener.listen(64)
        self.address = "127.0.0.1:%d" % self._listener.getsockname()[1]
        self._closed = threading.Event()
        self._sockets, self._lock = [], threading.Lock()
        threading.Thread(target=self._accept, daemon=True).start()

    def close(self):
        self._closed.set()
        self._listener.close()
        with self._lock:
            for s in self._sockets:
                _close(s)

    def _accept(self):
        while not self._closed.is_set():
            try:
                client, _ = self._listener.accept()
            except OSError:
                return
            self.connections += 1
            number = self.connections
            try:
                upstream = socket.create_connection(self.target, timeout=10)
            except OSError:
                _close(client)
                continue
            for s in (client, upstream):
                s.setsockopt(socket.IPPROTO_TCP, socket.TCP_NODELAY, 1)
                s.settimeout(None)
            with self._lock:
                self._sockets += [client, upstream]
            pair = (client, upstream)
            self._pump(client, upstream, pair, None)
            self._pump(upstream, client, pair, number)

    def _pump(self, src, dst, pair, server_number):
        """Copies src to dst, each chunk delivered delay_s after it was read, in order."""
        queue, ready = collections.deque(), threading.Condition()

        def read():
            while True:
                try:
                    data = src.recv(65536)
                except OSError:
                    data = b""
                if data and server_number is not None and self.server_bytes is not None \
                        and self.server_bytes(server_number, data) is False:
                    data = b""
                with ready:
                    queue.append((time.monotonic() + self.delay_s, data))
                    ready.notify()
                if not data:
                    return

        def write():
            while True:
                with ready:
                    while not queue:
                        ready.wait()
                    due, data = queue.popleft()
                wait = due - time.monotonic()
                if wait > 0:
                    time.sleep(wait)  # the link's delay itself, not a wait for a condition
                if not data:
                    for s in pair:
                        _close(s)
                    return
                try:
                    dst.sendall(data)
                except OSError:
                    for s in pair:
                        _close(s)
                    return

        threading.Thread(target=read, daemon=True).start()
        threading.Thread(target=write, daemon=True).start()


def _close(s):
    try:
        s.shutdown(socket.SHUT_RDWR)
    except OSError:
        pass
    s.close()


def http2_frames(buffer):
    """Splits whole HTTP/2 frames off the front of `buffer` (a bytearray): [(type, flags, stream id)]."""
    frames = []
    while len(buffer) >= 9:
        length = int.from_bytes(buffer[0:3], "big")
        if len(buffer) < 9 + length:
            break
        frames.append((buffer[3], buffer[4], int.from_bytes(buffer[5:9], "big") & 0x7FFFFFFF))
        del buffer[:9 + length]
    return frames


HTTP2_HEADERS = 0x1
