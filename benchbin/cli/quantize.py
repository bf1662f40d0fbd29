"""``benchbin quantize CARD --dataset DIR``: calibrate a GQ-CNN's int8 path and measure its cost
(``benchbin/learn/int8_calibration.py``), writing ``<card stem>.int8.json`` beside the card."""

from __future__ import annotations

import json

from .exits import EXIT_OK


def cmd_quantize(args) -> int:
    from ..kinds.quantize import quantize_from_dataset
    from ..learn.int8_calibration import write_calibration

    cal = quantize_from_dataset(args.card, args.dataset, rows=args.rows, val_rows=args.val_rows, seed=args.seed)
    path = write_calibration(args.card, cal)
    if args.json:
        print(json.dumps({"calibration": str(path), **cal.model_dump()}, indent=2))
    else:
        a = cal.accuracy
        print(
            f"wrote {path}\n"
            f"calibrated on {cal.source.rows} rows; on {a.rows} validation rows: AP fp32 {a.ap_fp32:.4f}, "
            f"int8 {a.ap_int8:.4f} ({a.ap_delta:+.4f}; bound {cal.ap_bound}: "
            f"{'met' if cal.meets_bounds else 'NOT met'}), max |delta p| {a.max_abs_prob_delta:.4f}, "
            f"mean {a.mean_abs_prob_delta:.5f} ({a.cpu})"
        )
    return EXIT_OK


def add_parser(sub, parser_class) -> None:
    from .grasps import positive_int

    p = sub.add_parser(
        "quantize",
        help="calibrate a GQ-CNN's int8 inference on a dataset and measure its accuracy cost",
        description="Calibrate the int8 path of the GQ-CNN a model card names (the largest activation "
        "at each quantized layer over training rows of DIR), measure fp32 against int8 on its validation "
        "rows (AP, max and mean |delta p|) on this CPU, and write <card stem>.int8.json beside the card, "
        "which a policy's dtype: int8 (and dtype: auto, where the AP bound is met) reads.",
    )
    p.add_argument("card", metavar="CARD", help="the model card (.json)")
    p.add_argument("--dataset", required=True, metavar="DIR", help="a GQ-CNN dataset folder (its manifest.json)")
    p.add_argument("--rows", type=positive_int, default=2000, help="training rows to calibrate on (default 2000)")
    p.add_argument("--val-rows", type=positive_int, default=20000, help="validation rows to measure on (default 20000)")
    p.add_argument("--seed", type=int, default=0, help="the split's and the noise's seed (default 0)")
    p.add_argument("--json", action="store_true", help="print the calibration as JSON")
    p.set_defaults(func=cmd_quantize)
