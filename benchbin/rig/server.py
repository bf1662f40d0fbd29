"""The rig server's HTTP side (standard library only): routing under ``/v1/``, the bearer token
on every request before anything else happens, request limits, strict JSON, TLS.

Nothing a client sends names a file or code: the driver, its folder or protocol, the state folder
and the workspace box are fixed on the server's command line.
"""

from __future__ import annotations

import logging
import re
import socket
import ssl
import threading
from http.server import BaseHTTPRequestHandler, ThreadingHTTPServer
from urllib.parse import parse_qs, urlsplit

from pydantic import ValidationError

from ..errors import InputError, first_validation_problem
from .auth import bearer_matches, check_bind
from .service import RigService
from .wire import (ID_RE, JSON_TYPE, MAX_REQUEST_BYTES, OBSERVATION_TYPE, PREFIX, PROTOCOL_VERSION, VERSION_HEADER,
                   ExecuteRequest, Refused, ResetRequest, dumps, loads)

log = logging.getLogger("benchbin.rig")

_ROUTES = {  # path -> allowed methods
    f"{PREFIX}/status": ("GET",),
    f"{PREFIX}/reset": ("POST",),
    f"{PREFIX}/observe": ("GET",),
    f"{PREFIX}/execute": ("POST",),
    f"{PREFIX}/stop": ("POST",),
}
_EXECUTE_ID = re.compile(rf"{PREFIX}/execute/(?P<id>[^/]+)")


class _HTTPServer(ThreadingHTTPServer):
    daemon_threads = True
    rig: "RigServer"

    def handle_error(self, request, client_address):  # a client that hangs up or fails TLS is no traceback
        import sys

        log.info("connection from %s ended: %s", client_address[0], sys.exc_info()[1])


class _Handler(BaseHTTPRequestHandler):
    protocol_version = "HTTP/1.1"
    server_version = f"benchbin-rig/{PROTOCOL_VERSION}"
    sys_version = ""

    def setup(self):
        self.request.settimeout(self.server.rig.request_timeout_s)  # a silent client cannot hold a thread
        self.request.setsockopt(socket.IPPROTO_TCP, socket.TCP_NODELAY, 1)  # headers and body go out at once
        if isinstance(self.request, ssl.SSLSocket):
            self.request.do_handshake()  # here, in the connection's thread, not in the accept loop
        super().setup()

    def log_message(self, format, *args):
        log.info("%s %s", self.address_string(), format % args)

    def do_GET(self):
        self._serve("GET")

    def do_POST(self):
        self._serve("POST")

    def do_PUT(self):
        self._serve("PUT")

    def do_DELETE(self):
        self._serve("DELETE")

    def do_PATCH(self):
        self._serve("PATCH")

    # --------------------------------------------------------------------------------------------
    def _send(self, status: int, body: bytes, ctype: str, headers: dict | None = None) -> None:
        self.send_response(status)
        self.send_header("Content-Type", ctype)
        self.send_header("Content-Length", str(len(body)))
        self.send_header(VERSION_HEADER, str(PROTOCOL_VERSION))
        self.send_header("Cache-Control", "no-store")
        for k, v in (headers or {}).items():
            self.send_header(k, v)
        if self.close_connection:
            self.send_header("Connection", "close")
        self.end_headers()
        self.wfile.write(body)

    def _error(self, status: int, code: str, message: str, headers: dict | None = None) -> None:
        self._send(status, dumps({"error": code, "message": message}), JSON_TYPE, headers)

    def _body(self) -> bytes:
        if "chunked" in self.headers.get("Transfer-Encoding", "").lower():
            self.close_connection = True
            raise Refused(411, "length_required", "chunked bodies are not accepted: send Content-Length")
        length = self.headers.get("Content-Length")
        if length is None:
            self.close_connection = True
            raise Refused(411, "length_required", "a POST needs a Content-Length header")
        try:
            n = int(length)
            if n < 0:
                raise ValueError
        except ValueError:
            self.close_connection = True
            raise Refused(400, "bad_request", f"Content-Length {length!r} is not a byte count") from None
        limit = self.server.rig.max_request_bytes
        if n > limit:
            self.close_connection = True  # the body stays unread
            raise Refused(413, "too_large", f"request body of {n} bytes exceeds the limit of {limit} bytes")
        data = self.rfile.read(n)
        self._consumed = True
        if len(data) != n:
            self.close_connection = True
            raise Refused(400, "bad_request", f"body ended after {len(data)} of {n} bytes")
        return data

    def _json(self, model):
        data = self._body()
        ctype = self.headers.get("Content-Type", "").split(";")[0].strip().lower()
        if ctype != JSON_TYPE:
            raise Refused(415, "unsupported_media_type", f"send {JSON_TYPE}, not {ctype or 'no Content-Type'}")
        try:
            obj = loads(data) if data else {}
        except (ValueError, UnicodeDecodeError) as exc:
            raise Refused(400, "bad_json", f"request body is not valid JSON: {exc}") from None
        if not isinstance(obj, dict):
            raise Refused(400, "bad_json", f"request body must be a JSON object, got {type(obj).__name__}")
        if model is None:
            if obj:
                raise Refused(422, "invalid", f"this endpoint takes an empty object, got keys {sorted(obj)}")
            return None
        try:
            return model.model_validate(obj)
        except ValidationError as exc:
            raise Refused(422, "invalid", first_validation_problem(exc)) from None

    def _drain(self) -> None:
        """Before an early answer: read a small unread body (so the client reads the answer rather than
        a reset connection), or close the connection after answering when it is large or unknown."""
        if getattr(self, "_consumed", False):
            return
        self._consumed = True
        length = self.headers.get("Content-Length", "0")
        if "chunked" in self.headers.get("Transfer-Encoding", "").lower() or not length.isdigit() \
                or int(length) > self.server.rig.max_request_bytes:
            self.close_connection = True
            return
        try:
            self.rfile.read(int(length))
        except OSError:
            self.close_connection = True

    def _query(self, query: str) -> tuple[str, int]:
        try:
            q = parse_qs(query, keep_blank_values=True, strict_parsing=True, max_num_fields=4)
        except ValueError as exc:
            raise Refused(400, "bad_request", f"query string: {exc}") from None
        if sorted(q) != ["seq", "trial_uid"] or any(len(v) != 1 for v in q.values()):
            raise Refused(400, "bad_request", f"observe takes ?trial_uid=U&seq=N once each, got {sorted(q)}")
        uid, seq = q["trial_uid"][0], q["seq"][0]
        if not ID_RE.fullmatch(uid):
            raise Refused(400, "bad_request", f"trial_uid {uid[:64]!r} is not an id")
        if not seq.isdigit() or len(seq) > 12:
            raise Refused(400, "bad_request", f"seq {seq[:20]!r} is not a whole number >= 0")
        return uid, int(seq)

    def _serve(self, method: str) -> None:
        rig = self.server.rig
        self._consumed = method not in ("POST", "PUT", "PATCH")
        try:
            if not bearer_matches(self.headers.get("Authorization"), rig.token):
                self._drain()  # read and dropped at most: nothing else happens
                return self._error(401, "unauthorized", "missing or wrong bearer token",
                                   {"WWW-Authenticate": 'Bearer realm="benchbin-rig"'})
            url = urlsplit(self.path)
            path, service = url.path, rig.service
            m = _EXECUTE_ID.fullmatch(path)
            if m and method == "GET":
                if not ID_RE.fullmatch(m["id"]):
                    raise Refused(400, "bad_request", f"{m['id'][:64]!r} is not an execute id")
                status, answer = service.execute_result(m["id"])
                return self._send(status, dumps(answer), JSON_TYPE)
            allowed = _ROUTES.get(path) or (("GET",) if m else None)
            if allowed is None:
                raise Refused(404, "not_found", f"no endpoint {path[:200]} (this server speaks {PREFIX}/)")
            if method not in allowed:
                raise Refused(405, "method_not_allowed", f"{path} takes {', '.join(allowed)}, not {method}")
            if path.endswith("/status"):
                return self._send(200, dumps(service.status()), JSON_TYPE)
            if path.endswith("/observe"):
                body = service.observe(*self._query(url.query))
                return self._send(200, body, OBSERVATION_TYPE)
            if path.endswith("/reset"):
                return self._send(200, dumps(service.reset(self._json(ResetRequest))), JSON_TYPE)
            if path.endswith("/execute"):
                status, answer = service.execute(self._json(ExecuteRequest))
                return self._send(status, dumps(answer), JSON_TYPE)
            self._json(None)
            return self._send(200, dumps(service.stop()), JSON_TYPE)
        except Refused as exc:
            self._drain()
            return self._error(exc.status, exc.code, exc.message,
                               {"Allow": ", ".join(_ROUTES.get(urlsplit(self.path).path, ()))} if exc.status == 405 else None)
        except (ConnectionError, TimeoutError):
            self.close_connection = True
        except Exception as exc:  # a bug here must not kill the server; the client gets a 500 it can report
            log.exception("internal error serving %s %s", method, self.path)
            self.close_connection = True
            try:
                self._error(500, "internal", f"{type(exc).__name__}: {exc}")
            except OSError:
                pass


class RigServer:
    """``benchbin rig serve``: a RigService behind HTTP(S) on ``host:port`` (port 0 = any free one)."""

    def __init__(self, service: RigService, token: str, host: str = "127.0.0.1", port: int = 8765,
                 cert: str | None = None, key: str | None = None, allow_insecure_remote: bool = False,
                 max_request_bytes: int = MAX_REQUEST_BYTES, request_timeout_s: float = 60.0):
        if (cert is None) != (key is None):
            raise InputError("--cert and --key go together (TLS needs both)")
        check_bind(host, cert is not None, allow_insecure_remote)
        self.service, self.token = service, token
        self.max_request_bytes, self.request_timeout_s = max_request_bytes, request_timeout_s
        self.tls = cert is not None
        try:
            self.httpd = _HTTPServer((host, port), _Handler)
        except OSError as exc:
            raise InputError(f"--host {host} --port {port}: cannot listen there ({exc.strerror or exc})") from None
        self.httpd.rig = self
        if cert is not None:
            ctx = ssl.SSLContext(ssl.PROTOCOL_TLS_SERVER)
            ctx.minimum_version = ssl.TLSVersion.TLSv1_2
            try:
                ctx.load_cert_chain(cert, key)
            except (OSError, ssl.SSLError) as exc:
                self.httpd.server_close()
                raise InputError(f"--cert {cert} --key {key}: cannot load them ({exc})") from None
            self.httpd.socket = ctx.wrap_socket(self.httpd.socket, server_side=True, do_handshake_on_connect=False)
        self.host, self.port = host, self.httpd.server_address[1]
        self._thread: threading.Thread | None = None

    @property
    def url(self) -> str:
        host = f"[{self.host}]" if ":" in self.host else self.host
        return f"{'https' if self.tls else 'http'}://{host}:{self.port}"

    def serve_forever(self) -> None:
        self.httpd.serve_forever(poll_interval=0.2)

    def start(self) -> "RigServer":
        """Serve from a background thread (tests, benchmarks)."""
        self._thread = threading.Thread(target=self.serve_forever, name="rig-server", daemon=True)
        self._thread.start()
        return self

    def close(self) -> None:
        if self._thread is not None:
            self.httpd.shutdown()
            self._thread.join()
        self.httpd.server_close()
        self.service.state.close()
        self.service.driver.close()


def open_server(driver, token: str, state_dir, workspace=None, **kwargs) -> RigServer:
    """A RigServer for ``driver`` with its journal in ``state_dir`` (restoring the trial it holds)
    and ``workspace`` (default: the driver's own box; a driver without one needs it given)."""
    from .state import StateLog

    box = workspace or driver.workspace()
    if box is None:
        raise InputError(f"rig driver {driver.name!r} has no default workspace box: pass --workspace "
                         "x0,y0,z0,x1,y1,z1 (robot frame, metres)")
    state = StateLog(state_dir)
    try:
        return RigServer(RigService(driver, state, box), token, **kwargs)
    except BaseException:
        state.close()
        raise
