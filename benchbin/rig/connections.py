"""The rig server's connections: at most ``max_connections`` served at once (one thread each;
the next gets 503 ``busy`` and is closed at once), a watchdog that closes a connection whose
request does not arrive whole within ``request_timeout_s``, and the operator's release requests
polled between connections.
"""

from __future__ import annotations

import logging
import socket
import ssl
import sys
import threading
import time
from http.server import ThreadingHTTPServer

from . import release
from ..cell.messages import PROTOCOL_VERSION, dumps

log = logging.getLogger("benchbin.rig")

MAX_CONNECTIONS = 16
REQUEST_TIMEOUT_S = 60.0
_BUSY = (
    b"HTTP/1.1 503 Service Unavailable\r\nContent-Type: application/json\r\nConnection: close\r\n"
    b"Benchbin-Rig-Protocol: " + str(PROTOCOL_VERSION).encode() + b"\r\nContent-Length: "
)


class Watchdog:
    """Closes connections whose request is overdue (one thread for all of them)."""

    def __init__(self):
        self._due: dict[socket.socket, float] = {}
        self._lock = threading.Lock()
        self._thread = threading.Thread(target=self._run, name="rig-watchdog", daemon=True)
        self._closed = threading.Event()
        self._thread.start()

    def arm(self, sock: socket.socket, seconds: float) -> None:
        with self._lock:
            self._due[sock] = time.monotonic() + seconds

    def disarm(self, sock: socket.socket) -> None:
        with self._lock:
            self._due.pop(sock, None)

    def _run(self) -> None:
        while not self._closed.wait(0.1):
            now = time.monotonic()
            with self._lock:
                late = [s for s, due in self._due.items() if due < now]
                for s in late:
                    del self._due[s]
            for s in late:
                log.info("closing a connection whose request did not arrive in time")
                try:
                    s.shutdown(socket.SHUT_RDWR)
                except OSError:
                    pass

    def close(self) -> None:
        self._closed.set()


class BoundedHTTPServer(ThreadingHTTPServer):
    daemon_threads = True
    rig = None  # the RigServer it serves (its token, limits and service), set by RigServer

    def __init__(self, *args, max_connections: int = MAX_CONNECTIONS, **kwargs):
        super().__init__(*args, **kwargs)
        self.slots = threading.BoundedSemaphore(max_connections)
        self.watchdog = Watchdog()

    def process_request(self, request, client_address):
        if not self.slots.acquire(blocking=False):  # full: answered and closed here, no thread made
            body = dumps(
                {"error": "busy", "message": "the rig server is serving its maximum of connections; retry shortly"}
            )
            try:
                request.settimeout(0.5)
                if not isinstance(request, ssl.SSLSocket):  # a TLS socket has not shaken hands yet
                    request.sendall(_BUSY + str(len(body)).encode() + b"\r\n\r\n" + body)
            except OSError:
                pass
            self.shutdown_request(request)
            return
        try:
            super().process_request(request, client_address)
        except BaseException:
            self.slots.release()
            raise

    def process_request_thread(self, request, client_address):
        try:
            super().process_request_thread(request, client_address)
        finally:
            self.watchdog.disarm(request)
            self.slots.release()

    def service_actions(self):
        try:
            release.poll(self.rig.service)
        except Exception:  # an operator's request that cannot be carried out must not stop the server
            log.exception("operator release failed")

    def handle_error(self, request, client_address):  # a client that hangs up or fails TLS is no traceback
        log.info("connection from %s ended: %s", client_address[0], sys.exc_info()[1])
