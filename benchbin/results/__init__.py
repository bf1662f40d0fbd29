"""The result store: append-only, resumable run directories."""

from .store import RunData, RunStore, load_run

__all__ = ["RunData", "RunStore", "load_run"]
