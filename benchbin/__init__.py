"""benchbin: benchmark and evaluation harness for robot bin-picking grasp policies.

``benchbin.load_run(path)`` reads a run folder as pandas tables (``.attempts``, ``.trials``,
``.meta``; see ``benchbin.results.frames``); it is imported on first use, so ``import benchbin``
stays light.
"""

from .versions import __version__

__all__ = ["__version__", "load_run"]


def __getattr__(name: str):
    if name == "load_run":
        from .results.frames import load_run

        return load_run
    raise AttributeError(f"module 'benchbin' has no attribute {name!r}")
