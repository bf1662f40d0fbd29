"""The rig server (standard library only): a RigService behind HTTP(S), its TLS and bind checks.
Each request is read and routed by ``handler.py`` (routing under ``/v2/``, the bearer token on
every request before anything else happens, request limits, strict JSON); its connections are
bounded by ``connections.py``.

Connections are bounded: at most ``max_connections`` are served at once (one thread each; the
next gets 503 ``busy`` and is closed at once). Each request must arrive whole, from the moment the
connection waits for it to the last byte of its body, within ``request_timeout_s``, however slowly
its bytes trickle in; a watchdog closes a connection that overruns. Every answer is JSON, the
server's own HTTP errors (a malformed request line, an unknown method) included.

Nothing a client sends names a file or code: the driver, its folder or protocol, the state folder
and the workspace box are fixed on the server's command line.
"""

from __future__ import annotations

import logging
import ssl
import threading

from ..errors import InputError, first_validation_problem
from ..cell.auth import check_bind
from .connections import MAX_CONNECTIONS, REQUEST_TIMEOUT_S, BoundedHTTPServer
from .handler import RigHandler
from .lease import DEFAULT_IDLE_S
from ..cell.pose_limits import DEFAULT_MAX_TILT_DEG, PoseLimits
from .service import RigService
from .state import StateLog
from ..cell.messages import MAX_REQUEST_BYTES

__all__ = ["MAX_CONNECTIONS", "REQUEST_TIMEOUT_S", "RigServer", "open_server"]

log = logging.getLogger("benchbin.rig")


class RigServer:
    """``benchbin rig serve``: a RigService behind HTTP(S) on ``host:port`` (port 0 = any free one)."""

    def __init__(
        self,
        service: RigService,
        token: str,
        host: str = "127.0.0.1",
        port: int = 8765,
        cert: str | None = None,
        key: str | None = None,
        allow_insecure_remote: bool = False,
        max_request_bytes: int = MAX_REQUEST_BYTES,
        request_timeout_s: float = REQUEST_TIMEOUT_S,
        max_connections: int = MAX_CONNECTIONS,
    ):
        if (cert is None) != (key is None):
            raise InputError("--cert and --key go together (TLS needs both)")
        check_bind(host, cert is not None, allow_insecure_remote)
        self.service, self.token = service, token
        self.max_request_bytes, self.request_timeout_s = max_request_bytes, request_timeout_s
        self.tls = cert is not None
        try:
            self.httpd = BoundedHTTPServer((host, port), RigHandler, max_connections=max_connections)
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
        self.httpd.watchdog.close()
        self.httpd.server_close()
        self.service.state.close()
        self.service.driver.close()


def open_server(
    driver,
    token: str,
    state_dir,
    workspace=None,
    gripper_width_m: tuple[float, float] | None = None,
    max_tilt_deg: float = DEFAULT_MAX_TILT_DEG,
    lease_idle_s: float = DEFAULT_IDLE_S,
    **kwargs,
) -> RigServer:
    """A RigServer for ``driver`` with its journal in ``state_dir`` (restoring the trial it holds),
    ``workspace`` (default: the driver's own box), ``gripper_width_m`` (default: the driver's
    range) and ``max_tilt_deg``; a driver without a default box or range needs it given."""
    box = workspace or driver.workspace()
    if box is None:
        raise InputError(
            f"rig driver {driver.name!r} has no default workspace box: pass --workspace "
            "x0,y0,z0,x1,y1,z1 (robot frame, metres)"
        )
    widths = gripper_width_m or driver.gripper_width_m()
    if widths is None:
        raise InputError(
            f"rig driver {driver.name!r} has no default gripper range: pass --gripper-width-m LO,HI "
            "(the jaw openings, metres, the gripper may be sent)"
        )
    try:
        limits = PoseLimits(max_tilt_deg=max_tilt_deg, min_width_m=widths[0], max_width_m=widths[1])
    except ValueError as exc:
        raise InputError(f"--max-tilt-deg / --gripper-width-m: {first_validation_problem(exc)}") from None
    if not lease_idle_s > 0:
        raise InputError(f"--lease-idle-s {lease_idle_s}: must be > 0 seconds")
    state = StateLog(state_dir)
    try:
        return RigServer(RigService(driver, state, box, limits, lease_idle_s), token, **kwargs)
    except BaseException:
        state.close()
        raise
