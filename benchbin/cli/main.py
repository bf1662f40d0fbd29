"""``benchbin``: the only place that prints and exits. Exit codes: 0 ok, 2 bad input, 1 internal
(``exits.py``); the commands are in ``commands.py`` and ``report.py``, the parser in ``parser.py``."""

from __future__ import annotations

import logging
import os
import signal
import sys

from ..errors import BenchbinError, InputError
from .exits import EXIT_INPUT, EXIT_INTERNAL
from .parser import build_parser

_AS_SCRIPT = False  # set by the console script; main() called from Python leaves stdout alone


def _mute_pybullet_exit_banner() -> None:
    """pybullet writes its build banner to stdout when the interpreter exits; stdout is ours (JSON)."""
    if _AS_SCRIPT and "pybullet" in sys.modules:
        sys.stdout.flush()
        os.dup2(os.open(os.devnull, os.O_WRONLY), 1)


class Terminated(KeyboardInterrupt):
    """SIGTERM, raised in the main process as an interrupt is, so that what a command holds (a pool of
    trial workers, a Ray cluster it started, a policy's child process) is shut down by its ``finally``
    blocks instead of being left running."""


def _on_sigterm_raise(main_pid: int) -> None:
    """SIGTERM raises ``Terminated`` in this process; a child forked from it (the ``fork`` start
    method) gets the default action back and dies at once, as it would have."""

    def handler(signum, frame):
        if os.getpid() != main_pid:
            signal.signal(signum, signal.SIG_DFL)
            os.kill(os.getpid(), signum)
            return
        raise Terminated()

    signal.signal(signal.SIGTERM, handler)


def main(argv: list[str] | None = None) -> int:
    try:
        return _main(argv)
    finally:
        _mute_pybullet_exit_banner()


# what an interrupted command kept, and how to go on, for the commands that keep something
RESUME_HINTS = {
    "run": "; finished trials are saved (continue with --resume)",
    "reproduce": "; finished stages are kept and the stage it was in resumes (run the same command again)",
}


def _main(argv: list[str] | None = None) -> int:
    args = build_parser().parse_args(argv)
    logging.basicConfig(
        level=logging.INFO if args.verbose else logging.WARNING,
        format="benchbin: %(levelname)s: %(message)s",
        stream=sys.stderr,
    )
    try:
        return args.func(args)
    except InputError as exc:
        print(f"benchbin: error: {exc}", file=sys.stderr)
        return EXIT_INPUT
    except KeyboardInterrupt as exc:
        how = "terminated" if isinstance(exc, Terminated) else "interrupted"
        print(f"benchbin: {how}{RESUME_HINTS.get(args.cmd, '')}", file=sys.stderr)
        return 143 if isinstance(exc, Terminated) else 130
    except BrokenPipeError:  # stdout closed early (`benchbin ... | head`): stop quietly, as Unix tools do
        if _AS_SCRIPT:
            os.dup2(os.open(os.devnull, os.O_WRONLY), sys.stdout.fileno())
        return 141
    except BenchbinError as exc:
        print(f"benchbin: error: {exc}", file=sys.stderr)
        return EXIT_INTERNAL
    except Exception as exc:  # the last line of defence: no bare tracebacks
        print(f"benchbin: internal error: {type(exc).__name__}: {exc}", file=sys.stderr)
        if args.verbose:
            import traceback

            traceback.print_exc()
        else:
            print("benchbin: run with -v for the traceback", file=sys.stderr)
        return EXIT_INTERNAL


def console_main() -> None:
    """The ``benchbin`` console script."""
    global _AS_SCRIPT
    _AS_SCRIPT = True
    _on_sigterm_raise(os.getpid())
    sys.exit(main())


if __name__ == "__main__":
    console_main()
