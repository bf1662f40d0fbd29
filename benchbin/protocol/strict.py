"""The base of every protocol section: unknown keys are errors, and every field is in the dump."""

from __future__ import annotations

from pydantic import BaseModel, ConfigDict


class Strict(BaseModel):
    """Base of every section: unknown keys are errors, defaults are validated, and every field is in
    the dump (the resolved protocol that run hashes hold, benchbin/protocol/resolve.py)."""

    model_config = ConfigDict(extra="forbid", validate_default=True)
