"""The robot cell's contract, which both sides read: the rig server (``benchbin/rig``) and the rig
backend that drives it over HTTP (``benchbin/backends/rig``). Its wire messages, its auth tokens,
its pose limits and its workspace box."""
