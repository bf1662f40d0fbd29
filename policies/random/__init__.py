"""``random``: the registry's entry point (``benchbin_policies.random:RandomPolicy``). Its params are
``config.py``, the policy ``policy.py``, what it is and how to use it ``README.md``."""

from .policy import RandomPolicy

__all__ = ["RandomPolicy"]
