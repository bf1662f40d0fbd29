"""The HTTP client of the rig backend: one kept-alive connection, timeouts, and retries with
exponential backoff for calls that got no answer.

Every v1 call is idempotent, so every one may be retried: status and stop by nature, observe by
its ``seq`` (a repeated one gets the same bytes), reset by its trial uid (repeated before any
execute, it gets the same answer), execute by its id (a repeated id gets the stored outcome, or
409 ``in_progress`` while the first runs). A call still unanswered after the retries raises
BackendUnavailable: the run stops with the trial unfinished, for ``--resume``.
"""

from __future__ import annotations

import http.client
import ssl
import time
from dataclasses import dataclass
from urllib.parse import urlsplit

from ...errors import BackendUnavailable, RigAuthError, RigError
from ...cell.messages import JSON_TYPE, PROTOCOL_VERSION, VERSION_HEADER, dumps, loads

MAX_ANSWER_BYTES = 256 << 20
# error codes after which the run cannot go on now but can later (--resume): not the trial's fault
UNAVAILABLE = {
    "stopped",
    "wrong_trial",
    "no_trial",
    "operator_unavailable",
    "trial_under_way",
    "cell_held",
    "trial_ended",
    "busy",
}


@dataclass
class Answer:
    status: int
    body: bytes
    content_type: str

    def json(self, what: str) -> dict:
        try:
            data = loads(self.body)
        except (ValueError, UnicodeDecodeError) as exc:
            raise RigError(f"{what}: the rig's answer ({self.status}) is not JSON: {exc}") from None
        if not isinstance(data, dict):
            raise RigError(f"{what}: the rig's answer ({self.status}) is not a JSON object")
        return data


class RigClient:
    def __init__(
        self,
        url: str,
        token: str,
        timeout_s: float = 10.0,
        retries: int = 3,
        backoff_s: float = 0.5,
        ca_file: str | None = None,
        max_answer_bytes: int = MAX_ANSWER_BYTES,
    ):
        u = urlsplit(url)
        self.url, self.host = url, u.hostname
        self.tls = u.scheme == "https"
        self.port = u.port or (443 if self.tls else 80)
        self.timeout_s, self.retries, self.backoff_s = timeout_s, retries, backoff_s
        self.max_answer_bytes = max_answer_bytes
        self._headers = {"Authorization": f"Bearer {token}", VERSION_HEADER: str(PROTOCOL_VERSION)}
        self._ctx = ssl.create_default_context(cafile=ca_file) if self.tls else None
        self._conn: http.client.HTTPConnection | None = None

    def _connection(self, timeout: float) -> http.client.HTTPConnection:
        if self._conn is None:
            if self.tls:
                self._conn = http.client.HTTPSConnection(self.host, self.port, timeout=timeout, context=self._ctx)
            else:
                self._conn = http.client.HTTPConnection(self.host, self.port, timeout=timeout)
        self._conn.timeout = timeout
        if self._conn.sock is not None:
            self._conn.sock.settimeout(timeout)
        return self._conn

    def _drop(self) -> None:
        if self._conn is not None:
            self._conn.close()
            self._conn = None

    def _once(self, method: str, path: str, body: bytes | None, timeout: float, extra: dict | None) -> Answer:
        conn = self._connection(timeout)
        headers = {**self._headers, **(extra or {})}
        if body is not None:
            headers["Content-Type"] = JSON_TYPE
        conn.request(method, path, body=body, headers=headers)
        resp = conn.getresponse()
        length = resp.getheader("Content-Length")
        if length is None or not length.isdigit() or int(length) > self.max_answer_bytes:
            self._drop()
            raise RigError(
                f"{method} {path}: the rig's answer has no usable Content-Length ({length!r}; at most "
                f"{self.max_answer_bytes} bytes are read)"
            )
        data = resp.read()
        if resp.will_close:
            self._drop()
        return Answer(resp.status, data, resp.getheader("Content-Type", ""))

    def call(
        self,
        method: str,
        path: str,
        payload: dict | None = None,
        *,
        timeout: float | None = None,
        what: str = "",
        retries: int | None = None,
        headers: dict | None = None,
    ) -> Answer:
        """One request, retried (after backoff_s, 2 x backoff_s, ...) while no answer comes."""
        body = dumps(payload) if payload is not None else (b"{}" if method == "POST" else None)
        tries = 1 + (self.retries if retries is None else retries)
        last: Exception | None = None
        for k in range(tries):
            if k:
                time.sleep(self.backoff_s * 2 ** (k - 1))
            try:
                ans = self._once(method, path, body, timeout or self.timeout_s, headers)
                if ans.status == 503 and ans.body.startswith(b'{"error":"busy"') and k + 1 < tries:
                    last = RigError("the server was serving its maximum of connections (503 busy)")
                    continue  # a full server answered before reading anything: try again
                return ans
            except ssl.SSLCertVerificationError as exc:
                self._drop()
                raise RigError(
                    f"rig at {self.url}: its TLS certificate is not trusted ({exc.verify_message}); give "
                    "backend.params.ca_file"
                ) from None
            except (OSError, http.client.HTTPException) as exc:
                self._drop()
                last = exc
        raise BackendUnavailable(
            f"rig at {self.url}: {what or f'{method} {path}'} got no answer after {tries} "
            f"tries ({type(last).__name__}: {last}); finished trials and every attempt so far "
            "are kept: run again with --resume once the rig answers"
        )

    def close(self) -> None:
        self._drop()


def check(ans: Answer, url: str, what: str, token_hint: str) -> dict:
    """The JSON of a 2xx answer; else the typed error: 401 RigAuthError (``token_hint`` says where the
    token came from), a temporary refusal BackendUnavailable, anything else RigError."""
    if ans.status == 401:
        raise RigAuthError(f"rig at {url} refused the token on {what} (401): check {token_hint}")
    data = ans.json(f"{what} at {url}")
    if 200 <= ans.status < 300:
        return data
    code, message = data.get("error", "?"), data.get("message", "")
    text = f"rig at {url}: {what} answered {ans.status} {code}: {message}"
    if code in UNAVAILABLE or ans.status == 503:
        raise BackendUnavailable(text + "; the trial is kept: --resume continues it")
    raise RigError(text)
