"""The SAPIEN 3 backend (``pip install 'benchbin[sapien]'``); importable without SAPIEN, which is
imported when a backend is made."""

from .backend import SapienBackend
from .config import SapienConfig

__all__ = ["SapienBackend", "SapienConfig"]
