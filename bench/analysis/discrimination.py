"""How well an object set tells policies apart: the spread of success from ``random`` to the
supervisor, and how many policy pairs' 95 % intervals separate.

python -m bench.analysis.discrimination RUN_DIR [RUN_DIR ...] [--metric success_rate] [--low random]
[--high supervisor] [--bootstrap 4000] [--json]

Per run folder (``benchbin run protocols/object-sets.yaml --out RUN_DIR``, one object set and one
judge each) and condition: each policy's metric with the report's interval (the studentized cluster
bootstrap over the trials that add to the metric, ``bootstrap.ratio_interval``); the spread, the
``--high`` policy's value minus the ``--low`` one's; and for every pair of policies the paired
difference on the heaps they share with the report's paired interval
(``bootstrap.paired_difference_interval``, pairs resampled): a pair *separates* when that interval
excludes 0. Also how many pairs' two marginal intervals do not overlap (a stricter reading).
"""

from __future__ import annotations

import argparse
import itertools

import numpy as np

from bench.figures import Figures, add_json_argument
from benchbin.report.bootstrap import contributing_trials, paired_difference_interval, ratio_interval, resample_counts
from benchbin.report.cells import build_cells
from benchbin.report.compare import pair_indices
from benchbin.report.metric_registry import METRIC, paired_trial_values
from benchbin.report.stats import seeded_rng
from benchbin.results.frames import load_run


def analyse(path: str, metric: str, low: str, high: str, b: int, seed: int) -> list[dict]:
    run = load_run(path)
    m = METRIC[metric]
    cells = build_cells(run, run.name, lambda p: p)
    objects = run.protocol["objects"]
    judge = run.protocol["backend"]["execution"]
    out = []
    for cond in run.condition_names():
        here = {pol: c for (cd, pol), c in cells.items() if cd == cond}
        values, cis = {}, {}
        for pol, c in here.items():
            num, den = m.parts(c)
            values[pol] = None if den.sum() == 0 else float(num.sum() / den.sum())
            keep = contributing_trials(m, c)  # as the report: the trials with a denominator
            rng = seeded_rng(seed, "disc", cond, pol)
            part = m.parts(c.subset(keep))
            ci = ratio_interval(*part, resample_counts(rng, len(keep), b)) if len(keep) >= 2 else None
            cis[pol] = None if ci is None else (float(ci[0]), float(ci[1]))
        pairs = []
        for a, r in itertools.combinations(here, 2):
            ia, ir = pair_indices(here[a], here[r])
            pa, pr = here[a].subset(ia), here[r].subset(ir)
            keep = np.flatnonzero(np.isfinite(paired_trial_values(m, pa)) & np.isfinite(paired_trial_values(m, pr)))
            pa, pr = pa.subset(keep), pr.subset(keep)
            counts = resample_counts(seeded_rng(seed, "disc-pair", cond, a, r), len(keep), b)
            ci = paired_difference_interval(m, pa, pr, counts) if len(keep) >= 2 else None
            na, da = m.parts(pa)
            nr, dr = m.parts(pr)
            diff = float(na.sum() / da.sum() - nr.sum() / dr.sum()) if da.sum() and dr.sum() else None
            sep = ci is not None and (ci[0] > 0 or ci[1] < 0)
            ca, cr = cis[a], cis[r]
            apart = ca is not None and cr is not None and (ca[0] > cr[1] or cr[0] > ca[1])
            pairs.append(
                {
                    "a": a,
                    "b": r,
                    "pairs": int(len(keep)),
                    "difference": diff,
                    "ci": None if ci is None else [float(ci[0]), float(ci[1])],
                    "separates": bool(sep),
                    "marginals_apart": bool(apart),
                }
            )
        spread = values[high] - values[low] if values.get(high) is not None and values.get(low) is not None else None
        out.append(
            {
                "run": path,
                "objects": objects.get("set") or objects.get("path"),
                "split": objects.get("split"),
                "judge": judge,
                "condition": cond,
                "trials": {p: int(c.n_trials) for p, c in here.items()},
                "values": values,
                "cis": cis,
                "spread": spread,
                "pairs": pairs,
                "separating": sum(p["separates"] for p in pairs),
                "marginals_apart": sum(p["marginals_apart"] for p in pairs),
            }
        )
    return out


SCALE = [100]  # the metric's print scale (100: a fraction printed in %), set in main


def _pct(x) -> str:
    return "n/a" if x is None else f"{SCALE[0] * x:.1f}"


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("runs", nargs="+")
    ap.add_argument("--metric", default="success_rate", help="a ratio metric of the registry")
    ap.add_argument("--low", default="random")
    ap.add_argument("--high", default="supervisor")
    ap.add_argument("--bootstrap", type=int, default=4000)
    ap.add_argument("--seed", type=int, default=0)
    add_json_argument(ap)
    args = ap.parse_args()
    if METRIC.get(args.metric) is None or METRIC[args.metric].parts is None:
        ap.error(f"--metric: {args.metric!r} is not a ratio metric of the registry")
    SCALE[0] = METRIC[args.metric].scale
    with Figures(__spec__, args) as fig:
        rows = [
            r for path in args.runs for r in analyse(path, args.metric, args.low, args.high, args.bootstrap, args.seed)
        ]
        for r in rows:
            vals = ", ".join(
                f"{p} {_pct(v)}" + ("" if r["cis"][p] is None else f" [{_pct(r['cis'][p][0])}, {_pct(r['cis'][p][1])}]")
                for p, v in r["values"].items()
            )
            print(f"{r['objects']} ({r['split']}), {r['judge']}, {r['condition']}: {vals}")
            print(
                f"  spread {args.high} - {args.low}: {_pct(r['spread'])} points; pairs separating (paired 95 % "
                f"interval excludes 0): {r['separating']} of {len(r['pairs'])}; marginal intervals apart: "
                f"{r['marginals_apart']}"
            )
            for p in r["pairs"]:
                ci = "n/a" if p["ci"] is None else f"[{_pct(p['ci'][0])}, {_pct(p['ci'][1])}]"
                print(f"    {p['a']} - {p['b']}: {_pct(p['difference'])} {ci} ({p['pairs']} pairs)")
        fig["rows"] = rows


if __name__ == "__main__":
    main()
