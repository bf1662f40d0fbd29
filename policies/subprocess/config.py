"""The params of ``subprocess`` (``SubprocessConfig``); the policy is ``policy.py``."""

from __future__ import annotations

import os
import shutil
from pathlib import Path

from pydantic import Field, field_validator

from benchbin.policy import PolicyConfig
from benchbin.wire.child_env import DENY_PATTERNS, RIG_TOKEN_ENV, unpassable


class SubprocessConfig(PolicyConfig):
    timeout_s: float = Field(10.0, gt=0, description="longest wait for a reply to reset or plan, in seconds")
    startup_timeout_s: float = Field(60.0, gt=0, description="longest wait from start to the hello reply")
    env: dict[str, str] | None = Field(
        None,
        description=(
            "variables set for the child, on top of benchbin's environment less its secrets (see env_pass); "
            "never BENCHBIN_RIG_TOKEN"
        ),
    )
    env_pass: list[str] = Field(
        default_factory=list,
        description=(
            f"variables benchbin withholds from the child as secrets ({RIG_TOKEN_ENV}, and any whose name holds "
            f"{', '.join(DENY_PATTERNS)}, in any case) to pass to it anyway, e.g. [HF_TOKEN]; their values may then "
            "appear unredacted in what the child says. A name not set in benchbin's environment is simply not "
            f"passed. {RIG_TOKEN_ENV} cannot be passed"
        ),
    )
    cwd: str | None = Field(None, description="the child's working directory (default: benchbin's)")
    command: list[str] = Field(..., min_length=1, description="argv of the child, e.g. [python3, client.py]")

    @field_validator("env_pass")
    @classmethod
    def _not_the_rig_token(cls, v: list[str]) -> list[str]:
        for name in v:
            if unpassable(name):
                raise ValueError(f"{name!r} cannot be passed to a child: it is the rig server's bearer token")
        return v

    @field_validator("env")
    @classmethod
    def _rig_token_not_set(cls, v: dict[str, str] | None) -> dict[str, str] | None:
        for name in v or {}:
            if unpassable(name):
                raise ValueError(
                    f"{name!r} cannot be set for a child: {RIG_TOKEN_ENV} is the rig server's "
                    "bearer token, which no child gets"
                )
        return v

    @field_validator("cwd")
    @classmethod
    def _cwd_exists(cls, v: str | None) -> str | None:
        if v is not None and not Path(v).is_dir():
            raise ValueError(f"is not a directory: {v}")
        return v

    @field_validator("command")
    @classmethod
    def _executable(cls, v: list[str], info) -> list[str]:
        exe = v[0]
        if "/" in exe:
            path = Path(info.data.get("cwd") or ".") / exe
            if not (path.is_file() and os.access(path, os.X_OK)):
                raise ValueError(f"command[0] {exe!r} is not an executable file (resolved to {path.resolve()})")
        else:
            env = {**os.environ, **(info.data.get("env") or {})}
            if shutil.which(exe, path=env.get("PATH", os.defpath)) is None:
                raise ValueError(f"command[0] {exe!r} is not found on PATH")
        return v
