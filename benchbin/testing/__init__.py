"""Test helpers for plugin authors: ``check_backend(name)`` runs the backend conformance suite."""

from .backend import BACKEND_CHECKS, check_backend, run_check, skip_reason

__all__ = ["BACKEND_CHECKS", "check_backend", "run_check", "skip_reason"]
