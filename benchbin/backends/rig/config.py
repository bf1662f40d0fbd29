"""``backend: {name: rig, params: {...}}``: where the rig is and how to talk to it."""

from __future__ import annotations

from urllib.parse import urlsplit

from pydantic import Field, field_validator

from ...cell.auth import TOKEN_ENV
from ...cell.pose_limits import DEFAULT_MAX_TILT_DEG
from ...cell.workspace import WorkspaceBox
from ..base import BackendConfig


class RigConfig(BackendConfig):
    url: str = Field(description="the rig server, http://host:port or https://host:port")
    token_env: str = Field(TOKEN_ENV, description="environment variable holding the bearer token")
    token_file: str | None = Field(None, description="or a file holding it (owner-readable only)")
    ca_file: str | None = Field(
        None, description="https: a PEM certificate to trust (the server's own, when self-signed)"
    )
    timeout_s: float = Field(10.0, gt=0, description="status, observe, stop")
    execute_timeout_s: float = Field(120.0, gt=0, description="one grasp, from send to outcome")
    reset_timeout_s: float = Field(900.0, gt=0, description="a reset waits for the operator to build the heap")
    retries: int = Field(3, ge=0, description="retries of a call that got no answer (every v1 call is idempotent)")
    backoff_s: float = Field(0.5, ge=0, description="wait before the first retry; doubled for each next one")
    max_tilt_deg: float = Field(
        DEFAULT_MAX_TILT_DEG,
        gt=0,
        le=90,
        description="largest angle between a grasp's approach and the robot frame's -z; a "
        "grasp beyond it (or beyond the server's own limit) is refused before it is sent",
    )
    workspace_box_m: WorkspaceBox | None = Field(
        None,
        description="robot-frame box every grasp waypoint must lie in (default: from the protocol's sim "
        "section, x, y in [-0.3, 0.3] m and z in [-0.05, 0.5] m with the defaults)",
    )

    @field_validator("url")
    @classmethod
    def _url(cls, v: str) -> str:
        u = urlsplit(v)
        if u.scheme not in ("http", "https") or not u.hostname:
            raise ValueError("must be http://host:port or https://host:port")
        if u.path not in ("", "/") or u.query or u.fragment or u.username or u.password:
            raise ValueError("must be just scheme, host and port (the token goes in token_env, not the URL)")
        try:
            u.port
        except ValueError as exc:
            raise ValueError(f"bad port ({exc})") from None
        return v.rstrip("/")
