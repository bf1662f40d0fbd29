"""One HTTP request to the rig server: the bearer token before anything else, routing under
``/v2/``, strict request reading (one Content-Length, no chunked bodies, JSON objects validated
against the wire models, a bounded query string and lease header), and every answer as JSON, the
standard library's own HTTP errors included. What an endpoint does is the service's
(``service.py``).
"""

from __future__ import annotations

import logging
import re
import socket
import ssl
from http.server import BaseHTTPRequestHandler
from urllib.parse import parse_qs, urlsplit

from pydantic import ValidationError

from ..errors import first_validation_problem
from ..cell.auth import bearer_matches
from ..cell.messages import (
    ID_RE,
    JSON_TYPE,
    LEASE_HEADER,
    OBSERVATION_TYPE,
    PREFIX,
    PROTOCOL_VERSION,
    VERSION_HEADER,
    EndRequest,
    ExecuteRequest,
    Refused,
    ResetRequest,
    dumps,
    loads,
)

log = logging.getLogger("benchbin.rig")

ROUTES = {  # path -> allowed methods
    f"{PREFIX}/status": ("GET",),
    f"{PREFIX}/reset": ("POST",),
    f"{PREFIX}/observe": ("GET",),
    f"{PREFIX}/execute": ("POST",),
    f"{PREFIX}/end": ("POST",),
    f"{PREFIX}/stop": ("POST",),
}
EXECUTE_ID = re.compile(rf"{PREFIX}/execute/(?P<id>[^/]+)")


class RigHandler(BaseHTTPRequestHandler):
    protocol_version = "HTTP/1.1"
    server_version = f"benchbin-rig/{PROTOCOL_VERSION}"
    sys_version = ""

    def setup(self):
        self.request.settimeout(self.server.rig.request_timeout_s)  # a silent client cannot hold a thread
        self.request.setsockopt(socket.IPPROTO_TCP, socket.TCP_NODELAY, 1)  # headers and body go out at once
        if isinstance(self.request, ssl.SSLSocket):
            self.server.watchdog.arm(self.request, self.server.rig.request_timeout_s)
            self.request.do_handshake()  # here, in the connection's thread, not in the accept loop
        super().setup()

    def handle_one_request(self):
        # the whole request (waiting for it, its line, headers and body) within request_timeout_s;
        # disarmed in _serve once the body is read (an execute may then run for minutes)
        self.server.watchdog.arm(self.request, self.server.rig.request_timeout_s)
        try:
            super().handle_one_request()
        finally:
            self.server.watchdog.disarm(self.request)

    def send_error(self, code, message=None, explain=None):
        """The standard library's own errors (bad request line, unknown method, headers too long) as
        JSON, the auth check first: an unknown method with no token is 401, with one 405."""
        self.close_connection = True
        if code == 501:  # no do_<METHOD>
            headers = getattr(self, "headers", None)
            if not bearer_matches(headers.get("Authorization") if headers else None, self.server.rig.token):
                return self._error(
                    401,
                    "unauthorized",
                    "missing or wrong bearer token",
                    {"WWW-Authenticate": 'Bearer realm="benchbin-rig"'},
                )
            return self._error(405, "method_not_allowed", f"method {str(self.command)[:20]!r} is not served")
        self._error(code, "bad_request", str(message or explain or "bad request")[:200])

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

    def do_HEAD(self):
        self._serve("HEAD")

    def do_OPTIONS(self):
        self._serve("OPTIONS")

    def do_TRACE(self):
        self._serve("TRACE")

    def do_CONNECT(self):
        self._serve("CONNECT")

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
        if self.command != "HEAD":
            self.wfile.write(body)

    def _error(self, status: int, code: str, message: str, headers: dict | None = None) -> None:
        self._send(status, dumps({"error": code, "message": message}), JSON_TYPE, headers)

    def _body(self) -> bytes:
        if "chunked" in self.headers.get("Transfer-Encoding", "").lower():
            self.close_connection = True
            raise Refused(411, "length_required", "chunked bodies are not accepted: send Content-Length")
        lengths = self.headers.get_all("Content-Length") or []
        if len(lengths) > 1:
            self.close_connection = True
            raise Refused(400, "bad_request", f"{len(lengths)} Content-Length headers: send one")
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
        self.server.watchdog.disarm(self.request)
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
        if (
            len(self.headers.get_all("Content-Length") or []) > 1
            or "chunked" in self.headers.get("Transfer-Encoding", "").lower()
            or not length.isdigit()
            or int(length) > self.server.rig.max_request_bytes
        ):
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

    def _lease(self) -> str | None:
        values = self.headers.get_all(LEASE_HEADER) or []
        if len(values) > 1:
            raise Refused(400, "bad_request", f"{len(values)} {LEASE_HEADER} headers: send one")
        if values and not ID_RE.fullmatch(values[0].strip()):
            raise Refused(400, "bad_request", f"the {LEASE_HEADER} header is not a lease")
        return values[0].strip() if values else None

    def _serve(self, method: str) -> None:
        rig = self.server.rig
        self._consumed = method not in ("POST", "PUT", "PATCH")
        if self._consumed:
            self.server.watchdog.disarm(self.request)
        try:
            if not bearer_matches(self.headers.get("Authorization"), rig.token):
                self._drain()  # read and dropped at most: nothing else happens
                return self._error(
                    401,
                    "unauthorized",
                    "missing or wrong bearer token",
                    {"WWW-Authenticate": 'Bearer realm="benchbin-rig"'},
                )
            url = urlsplit(self.path)
            path, service = url.path, rig.service
            m = EXECUTE_ID.fullmatch(path)
            if m and method == "GET":
                if not ID_RE.fullmatch(m["id"]):
                    raise Refused(400, "bad_request", f"{m['id'][:64]!r} is not an execute id")
                status, answer = service.execute_result(m["id"])
                return self._send(status, dumps(answer), JSON_TYPE)
            allowed = ROUTES.get(path) or (("GET",) if m else None)
            if allowed is None:
                raise Refused(404, "not_found", f"no endpoint {path[:200]} (this server speaks {PREFIX}/)")
            if method not in allowed:
                raise Refused(405, "method_not_allowed", f"{path} takes {', '.join(allowed)}, not {method}")
            lease = self._lease()
            if path.endswith("/status"):
                return self._send(200, dumps(service.status()), JSON_TYPE)
            if path.endswith("/observe"):
                body = service.observe(*self._query(url.query), lease)
                return self._send(200, body, OBSERVATION_TYPE)
            if path.endswith("/reset"):
                return self._send(200, dumps(service.reset(self._json(ResetRequest), lease)), JSON_TYPE)
            if path.endswith("/execute"):
                status, answer = service.execute(self._json(ExecuteRequest), lease)
                return self._send(status, dumps(answer), JSON_TYPE)
            if path.endswith("/end"):
                return self._send(200, dumps(service.end(self._json(EndRequest), lease)), JSON_TYPE)
            self._json(None)
            return self._send(200, dumps(service.stop()), JSON_TYPE)
        except Refused as exc:
            self._drain()
            return self._error(
                exc.status,
                exc.code,
                exc.message,
                {"Allow": ", ".join(ROUTES.get(urlsplit(self.path).path, ()))} if exc.status == 405 else None,
            )
        except (ConnectionError, TimeoutError):
            self.close_connection = True
        except Exception as exc:  # a bug here must not kill the server; the client gets a 500 it can report
            log.exception("internal error serving %s %s", method, self.path)
            self.close_connection = True
            try:
                self._error(500, "internal", f"{type(exc).__name__}: {exc}")
            except OSError:
                pass
