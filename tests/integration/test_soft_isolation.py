"""A protocol whose heaps may hold a soft body runs every trial in a worker process started for it
(benchbin/run/isolation.py): pybullet's deformable world keeps state that outlives its physics
server, so in one process the same heap of several soft bodies settled differently each time. The
others keep one process for all their trials."""

import json
import os
import subprocess
import sys
import textwrap

import pytest

from benchbin.run.isolation import soft_heaps
from builders import REPO_ROOT, make_protocol

SOFT = {"objects": {"set": "typical", "names": ["sponge", "soft_toy_duck", "foam_ball", "banana"]}}
RIGID = {"objects": {"set": "typical", "names": ["banana", "toy_block"]}}


@pytest.mark.parametrize(
    "layers, want",
    [
        ((SOFT,), True),
        ((RIGID,), False),
        (({"objects": {"set": "typical", "bodies": ["rigid", "articulated"]}},), False),  # no soft one left
        ((SOFT, {"backend": {"name": "sapien"}}), False),  # (refused by the checks: no soft bodies there)
        ((SOFT, {"backend": {"execution": "quasi_static"}}), False),
    ],
    ids=["soft", "rigid", "bodies-rigid", "sapien", "quasi-static"],
)
def test_which_protocols_get_a_process_per_trial(layers, want, tmp_path):
    assert soft_heaps(make_protocol(*layers), tmp_path) is want


PIDS = """
import json, os, sys
from pathlib import Path
sys.path[:0] = [{tests!r}, {tmp!r}]
from builders import make_protocol
from benchbin.run.executor import run_jobs
from benchbin.run.jobs import expand

if __name__ == "__main__":
    from pidtask import pid_task
    out = {{}}
    for name, layer in (("soft", {soft!r}), ("rigid", {rigid!r})):
        p = make_protocol(layer, {{"conditions": [{{"name": "c", "heap": {{"count": 2}}, "trials": 3}}]}})
        out[name] = list(run_jobs(p, Path("."), expand(p), 1, task=pid_task))
    out["parent"] = os.getpid()
    print(json.dumps(out))
"""


def test_each_soft_trial_runs_in_a_process_of_its_own_even_with_one_worker(tmp_path):
    (tmp_path / "pidtask.py").write_text("import os\n\n\ndef pid_task(ctx, job):\n    return os.getpid()\n")
    script = PIDS.format(tests=str(REPO_ROOT / "tests"), tmp=str(tmp_path), soft=SOFT, rigid=RIGID)
    env = {**os.environ, "PYTHONPATH": str(REPO_ROOT)}
    out = subprocess.run(
        [sys.executable, "-c", textwrap.dedent(script)], capture_output=True, text=True, env=env, timeout=300
    )
    assert out.returncode == 0, out.stderr[-3000:]
    got = json.loads(out.stdout.strip().splitlines()[-1])
    assert len(got["soft"]) == 3 and len(set(got["soft"])) == 3 and got["parent"] not in got["soft"]
    assert got["rigid"] == [got["parent"]] * 3  # one worker: in this process, one context for all


@pytest.mark.slow
def test_soft_heaps_are_the_same_in_every_run_of_one_process(tmp_path, monkeypatch):
    """The same two-trial protocol run twice through the executor in one process records the same
    attempts. Without a process per trial the second trial's heap (3 of sponge, soft toy duck, foam
    ball, banana) settled in 496 steps in the first run and 600 in the second, and the grasp planned
    on it moved 3 px (BENCHBIN_SOFT_SHARED=1 runs this test that way, and it fails)."""
    from pathlib import Path

    from benchbin.run import executor
    from benchbin.run.jobs import expand

    if os.environ.get("BENCHBIN_SOFT_SHARED") == "1":  # the check that this test can fail
        monkeypatch.setattr(executor, "soft_heaps", lambda protocol, base_dir: False)
    p = make_protocol(
        SOFT,
        conditions=[{"name": "c", "heap": {"count": 3}, "trials": 2}],
        stop={"max_attempts": 1},
        camera={"width_px": 160, "height_px": 120, "focal_px": [130.0, 132.5]},
    )
    runs = [
        [
            json.dumps(untimed(list(r)), default=str, sort_keys=True)
            for r in executor.run_jobs(p, Path(tmp_path), expand(p), 1)
        ]
        for _ in range(2)
    ]
    assert runs[0] == runs[1]


def untimed(d):
    """A record without what differs between runs by nature: times (``*_s``, the plan's included) and uids."""
    if isinstance(d, dict):
        return {k: untimed(v) for k, v in d.items() if not k.endswith("_s") and "uid" not in k}
    return [untimed(v) for v in d] if isinstance(d, list) else d
