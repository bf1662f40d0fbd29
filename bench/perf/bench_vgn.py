"""Rounds per minute of the VGN/GIGA clutter-removal protocols, and a short real run's GSR/DR.

Runs ``benchbin run protocols/vgn-<scene>.yaml`` with fewer rounds (``--rounds`` per policy) on
``--workers`` workers and reports rounds (trials) per minute of wall time, the whole ``benchbin run``
command (process start, the objects' validation and shutdown included), then
``benchbin report --json``'s GSR and DR: mean ± std over the seed groups and the cluster-bootstrap
95 % intervals over rounds.

    .venv/bin/python bench/bench_vgn.py                                  # random, 40 rounds, 2 workers
    .venv/bin/python bench/bench_vgn.py --policies random,force-closure --rounds 20 --seeds 4
"""

from __future__ import annotations

import argparse
import json
import subprocess
import sys
import tempfile
import time
from collections import Counter
from pathlib import Path

from bench.figures import Figures, add_json_argument

ROOT = Path(__file__).resolve().parents[2]  # the repository: its protocols/
BENCHBIN = str(Path(sys.executable).with_name("benchbin"))


def run_scene(
    scene: str, policies: list[str], rounds: int, seeds: int, workers: int, out: Path, extra: list[str]
) -> dict:
    run_dir = out / f"vgn-{scene}"
    reference = [] if "random" in policies else ["--set", "report.reference=null"]
    cmd = [
        BENCHBIN,
        "run",
        str(ROOT / "protocols" / f"vgn-{scene}.yaml"),
        "--out",
        str(run_dir),
        "--workers",
        str(workers),
        "--no-progress",
        "--json",
        "--set",
        f"conditions.0.trials={rounds}",
        "--set",
        f"report.seeds={seeds}",
        "--set",
        f"policies=[{', '.join(policies)}]",
        *reference,
        *extra,
    ]
    t0 = time.perf_counter()
    proc = subprocess.run(cmd, capture_output=True, text=True, cwd=out)
    wall = time.perf_counter() - t0
    if proc.returncode != 0:
        raise SystemExit(f"benchbin run failed ({proc.returncode}): {proc.stderr[-2000:]}")
    trials = [json.loads(l) for l in (run_dir / "trials.jsonl").read_text().splitlines() if l.strip()]
    rep = subprocess.run(
        [BENCHBIN, "report", str(run_dir), "--json", "--out", str(out / f"report-{scene}")],
        capture_output=True,
        text=True,
        cwd=out,
    )
    if rep.returncode != 0:
        raise SystemExit(f"benchbin report failed: {rep.stderr[-2000:]}")
    clutter = json.loads(rep.stdout)["clutter"]
    errors = sum(t["stop_reason"] == "error" for t in trials)
    return {
        "scene": scene,
        "rounds": len(trials),
        "wall_s": wall,
        "rounds_per_min": 60 * len(trials) / wall,
        "trial_errors": errors,
        "stop_reasons": dict(Counter(t["stop_reason"] for t in trials)),
        "clutter": clutter,
    }


def _pct(x) -> str:
    return "n/a" if x is None else f"{100 * x:.1f}"


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--scenes", default="pile,packed")
    ap.add_argument("--policies", default="random")
    ap.add_argument("--rounds", type=int, default=40, help="rounds (trials) per policy and scene")
    ap.add_argument("--seeds", type=int, default=4, help="report.seeds: groups the rounds are split into")
    ap.add_argument("--workers", type=int, default=2)
    ap.add_argument("--set", action="append", default=[], help="extra --set K=V for benchbin run")
    add_json_argument(ap)
    args = ap.parse_args(argv)
    with Figures(__spec__, args, argv) as fig:
        measure(args, fig)
    return 0


def measure(args, fig) -> None:
    extra = [x for kv in args.set for x in ("--set", kv)]
    with tempfile.TemporaryDirectory(prefix="bench-vgn-") as tmp:
        results = [
            run_scene(s, args.policies.split(","), args.rounds, args.seeds, args.workers, Path(tmp), extra)
            for s in args.scenes.split(",")
        ]
    fig["scenes"] = results
    for r in results:
        print(
            f"vgn-{r['scene']}: {r['rounds']} rounds in {r['wall_s']:.1f} s on {args.workers} workers = "
            f"{r['rounds_per_min']:.1f} rounds/min; stop reasons {r['stop_reasons']}; trial errors {r['trial_errors']}"
        )
        for c in r["clutter"]:
            print(
                f"  {c['label']}: GSR {_pct(c['gsr_mean'])} ± {_pct(c['gsr_std'])} (pooled {_pct(c['gsr'])} "
                f"[{_pct((c['gsr_ci'] or [None])[0])}, {_pct((c['gsr_ci'] or [None, None])[1])}]), "
                f"DR {_pct(c['dr_mean'])} ± {_pct(c['dr_std'])} (pooled {_pct(c['dr'])} "
                f"[{_pct((c['dr_ci'] or [None])[0])}, {_pct((c['dr_ci'] or [None, None])[1])}]), "
                f"{c['grasps']} grasps, {c['objects']} objects, {c['seeds']} seeds"
            )


if __name__ == "__main__":
    sys.exit(main())
