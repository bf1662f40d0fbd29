"""``subprocess``: the registry's entry point (``benchbin_policies.subprocess:SubprocessPolicy``). Its params are
``config.py``, the policy ``policy.py``, what it is and how to use it ``README.md``."""

from .policy import SubprocessPolicy

__all__ = ["SubprocessPolicy"]
