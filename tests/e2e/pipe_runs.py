"""What the ``subprocess`` policy tests share: the reference client's and the misbehaving children's
commands, a one-condition protocol that runs a child, and one trial of it."""

import sys

from benchbin.protocol import load_protocol
from benchbin.run.jobs import expand
from benchbin.run.trial import TrialContext, run_trial
from builders import REPO_ROOT, protocol_file

CLIENT = [sys.executable, "-m", "benchbin.wire.pipe_client"]
FAULTS = [sys.executable, str(REPO_ROOT / "tests" / "pipe_faults.py")]


def pipe_protocol(
    tmp_path,
    command,
    name="pipe",
    execution="quasi_static",
    count=3,
    trials=1,
    failures=3,
    attempts=4,
    timing=None,
    label="pipe",
    timeout=10,
):
    """``tmp_path / "<name>.yaml"``: seed 5, one condition ``h3`` of ``count`` objects and ``trials``
    trials on pybullet, the ``subprocess`` policy running ``command`` under the label ``label``."""
    return protocol_file(
        tmp_path / f"{name}.yaml",
        name=name,
        seed=5,
        backend={"name": "pybullet", "execution": execution},
        conditions=[{"name": "h3", "heap": {"count": count}, "trials": trials}],
        stop={"consecutive_failures": failures, "max_attempts": attempts},
        timing=timing or {},
        policies=[{"name": "subprocess", "label": label, "params": {"command": command, "timeout_s": timeout}}],
    )


def pipe_trial(tmp_path, command, **kw):
    """The first trial of ``pipe_protocol(tmp_path, command, **kw)``: (trial record, attempts)."""
    proto = load_protocol(pipe_protocol(tmp_path, command, **kw), [])
    ctx = TrialContext(proto, tmp_path)
    try:
        return run_trial(ctx, expand(proto)[0])
    finally:
        ctx.close()
