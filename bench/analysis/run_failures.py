"""Where a run's failed attempts go: streaks, repeats of the same spot, thin objects.

    python -m bench.analysis.run_failures RUN_DIR [--policy LABEL] [--near-px 10] [--thin-mm 16,20]

Per policy of a stored run (``benchbin run --out RUN_DIR``): executed attempts and failures, the
trials' outcome strings (1 success, 0 failure, - no grasp) with the longest failure run, how many
attempts that follow a failure plan within ``--near-px`` pixels of the failed grasp's centre (a
quasi-static failure leaves the heap as it was, so a memoryless policy tends to try the same spot
again) and the success rate of the first attempt, of attempts after a success and after a failure,
the success rate by the heap's friction, how many objects the last ``stop.consecutive_failures`` attempts
of each trial that the stop rule ended on failures touched or hit (more than one: a trial the
per-object count, ``stop.failures_on: same_object``, would have let go on, when the run counted in a row),
and how many failures touched an object whose smallest extent is under each ``--thin-mm``
(objects opened from the run's own protocol), with the objects that failed most. For a dynamic run
(attempts carrying the model's verdict, ``info.quasi_static``): the lift rate by that verdict, for
grasps touching an object under the largest ``--thin-mm`` and the others.
"""

from __future__ import annotations

import argparse
from collections import Counter, defaultdict

import numpy as np

from bench.figures import Figures, add_json_argument
from benchbin.objects import open_object_set
from benchbin.report.agreement import friction_bin, model_reason
from benchbin.protocol.schema import Protocol
from benchbin.results.store import load_run


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("run_dir")
    ap.add_argument("--policy", default=None, help="one policy label (default: every policy)")
    ap.add_argument("--near-px", type=float, default=10.0)
    ap.add_argument("--thin-mm", default="16,20")
    add_json_argument(ap)
    args = ap.parse_args()
    with Figures(__spec__, args):  # the figures are the printed lines (the record's "output")
        analyse(args)


def analyse(args) -> None:
    run = load_run(args.run_dir)
    protocol = Protocol.model_validate(run.meta["protocol"])
    objs = open_object_set(protocol.objects)
    k_stop = protocol.stop.consecutive_failures
    stop_reasons = {(t["condition"], t["trial"], t["policy"]): t.get("stop_reason") for t in run.trials}
    smallest: dict[str, float] = {}

    def extent_mm(name: str) -> float:
        if name not in smallest:
            smallest[name] = 1000 * float(np.sort(objs.asset(name.split("/")[-1]).mesh.extents)[0])
        return smallest[name]

    thin = [float(x) for x in args.thin_mm.split(",")]
    by_policy = defaultdict(lambda: defaultdict(list))
    frictions = {(t["condition"], t["trial"]): (t.get("info") or {}).get("friction") for t in run.trials}
    for a in run.attempts:
        by_policy[a["policy"]][(a["condition"], a["trial"])].append(a)
    for policy, trials in sorted(by_policy.items()):
        if args.policy is not None and policy != args.policy:
            continue
        executed = failed = after_failure = repeats = longest = 0
        by_history = defaultdict(lambda: [0, 0])  # first / after a success / after a failure -> [successes, n]
        by_friction = defaultdict(lambda: [0, 0])  # friction bin -> [successes, n]
        touched = Counter()
        by_verdict = defaultdict(lambda: [0, 0])  # (object class, model verdict) -> [lifts, attempts]
        lines = []
        ended = Counter()  # trials ended on failures -> distinct objects their last k_stop attempts met
        for key, attempts in sorted(trials.items()):
            attempts.sort(key=lambda a: a["attempt"])
            if stop_reasons.get((*key, policy)) == "consecutive_failures":
                ended[len({n for a in attempts[-k_stop:] for n in met_objects(a["info"])})] += 1
            run_len = 0
            lines.append(
                f"{key[0]}/{key[1]} "
                + "".join("1" if a["success"] else "-" if a["reason"] == "no_grasp" else "0" for a in attempts)
            )
            for prev, a in zip([None] + attempts[:-1], attempts):
                if a["reason"] == "no_grasp":
                    continue
                executed += 1
                history = (
                    "first"
                    if prev is None
                    else "after a success"
                    if prev["success"]
                    else "after a no-grasp call"
                    if prev["reason"] == "no_grasp"
                    else "after a failure"
                )
                by_history[history][0] += bool(a["success"])
                by_history[history][1] += 1
                mu = frictions.get(key)
                if mu is not None:
                    b = friction_bin(mu)
                    by_friction[b][0] += bool(a["success"])
                    by_friction[b][1] += 1
                if prev is not None and not prev["success"] and prev["plan"] and a["plan"]:
                    after_failure += 1
                    d = np.subtract(prev["plan"]["center_px"], a["plan"]["center_px"])
                    repeats += bool(np.linalg.norm(d) < args.near_px)
                verdict = verdict_key(a["info"])
                if verdict is not None:
                    names = a["info"].get("touched") or []
                    kind = (
                        "nothing touched"
                        if not names
                        else f"under {thin[-1]:g} mm"
                        if any(extent_mm(n) < thin[-1] for n in names)
                        else "thicker"
                    )
                    by_verdict[(kind, verdict)][0] += bool(a["success"])
                    by_verdict[(kind, verdict)][1] += 1
                if a["success"]:
                    run_len = 0
                    continue
                failed += 1
                run_len += 1
                longest = max(longest, run_len)
                names = touched_objects(a["info"])
                if names:
                    touched[names[0]] += 1
        print(
            f"{policy}: {executed} executed, {failed} failed, longest failure run {longest}; "
            f"{repeats} of {after_failure} attempts after a failure within {args.near_px:g} px of it"
        )
        print(
            "  success by history: "
            + ", ".join(f"{h} {k} / {n} ({100 * k / n:.1f} %)" for h, (k, n) in sorted(by_history.items()))
        )
        if ended:
            print(
                f"  trials the stop rule ended on failures: {sum(ended.values())}; objects their last {k_stop} "
                "attempts touched or hit: " + ", ".join(f"{n}: {k}" for n, k in sorted(ended.items()))
            )
        if by_friction:
            print(
                "  success by the heap's friction: "
                + ", ".join(f"{b} {k} / {n} ({100 * k / n:.1f} %)" for b, (k, n) in sorted(by_friction.items()))
            )
        for t in thin:
            n = sum(k for name, k in touched.items() if extent_mm(name) < t)
            print(f"  failures touching an object under {t:g} mm (smallest extent): {n} of {sum(touched.values())}")
        top = ", ".join(f"{name} ({extent_mm(name):.1f} mm) {k}" for name, k in touched.most_common(5))
        print(f"  objects failed most: {top}")
        if by_verdict:
            print("  dynamic lifts by the model's verdict on the same grasp, by the touched objects' smallest extent:")
            for (kind, verdict), (k, n) in sorted(by_verdict.items()):
                print(f"    {kind:<16} {verdict:<26} {k:>4} / {n:<4} lift ({100 * k / n:.1f} %)")
        print("  trials: " + "  ".join(lines))


def touched_objects(info: dict) -> list[str]:
    """The objects an attempt touched: the dynamic gripper's ``touched``, else the object the
    quasi-static model judged (``object``; none after a collision)."""
    return list(info.get("touched") or ([info["object"]] if info.get("object") else []))


def met_objects(info: dict) -> list[str]:
    """The objects an attempt touched (``touched_objects``) or collided with (the table left out)."""
    return touched_objects(info) + [n for n in info.get("collides_with") or [] if n != "table"]


def verdict_key(info: dict) -> str | None:
    """The model's verdict recorded on a dynamic attempt (``benchbin agreement``'s reasons), a
    collision counted with the table when the table is among what it hit; None when not recorded."""
    reason = model_reason(info)
    if reason == "unknown":
        return None
    if not reason.startswith("collision"):
        return reason
    return "collision: table" if "table" in reason else "collision: objects"


if __name__ == "__main__":
    main()
