"""``supervisor``: the registry's entry point (``benchbin_policies.supervisor:SupervisorPolicy``). Its params are
``config.py``, the policy ``policy.py``, what it is and how to use it ``README.md``."""

from .policy import SupervisorPolicy

__all__ = ["SupervisorPolicy"]
