"""``force-closure``: the registry's entry point (``benchbin_policies.force_closure:ForceClosurePolicy``).
Its params are ``config.py``, the policy ``policy.py``, what it is and how to use it ``README.md``."""

from .policy import ForceClosurePolicy

__all__ = ["ForceClosurePolicy"]
