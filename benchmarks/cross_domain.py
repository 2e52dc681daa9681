"""Generalisation, not fit: a detector scored on every real source, in-domain and never-seen
apart, with the domain gap and the operating point chosen on never-seen data.

    python benchmarks/cross_domain.py --model src/tlr/models/detector.onnx --name shipped
    python benchmarks/cross_domain.py --model runs/detector_v1.onnx --name v1

Sets (../shared/data):
- in-domain val: DTLD Duesseldorf + Kassel, Apollo 00080-00099 (cities and frames the training
  data's cameras took, never trained on);
- in-domain train (fit, not generalisation): udacity_site (it has no val split);
- never seen: indonesia (another country, phone cameras, another labelling team; never trained on).

The domain gap is in-domain val F1 minus never-seen F1, both at the model's operating point.
The best threshold on the never-seen set is reported beside it: the operating point is chosen
there (on the sweep of every never-seen set together), not on in-domain val.

Writes benchmarks/results/cross_domain_<name>.{json,md}. Leave-one-source-out trainings:
benchmarks/leave_one_out.py.
"""

from __future__ import annotations

import argparse
import json
import sys
import time
from pathlib import Path

sys.path.insert(0, str(Path(__file__).parent))
from _machine import describe  # noqa: E402

ROOT = Path(__file__).resolve().parents[1]
DATA = ROOT.parent / "shared" / "data"
SETS = (  # name, labels, split, kind
    ("dtld val", "dtld/labels.csv", "val", "in-domain val"),
    ("apollo val", "apollo/labels.csv", "val", "in-domain val"),
    ("udacity_site", "udacity_site/labels.csv", "train", "in-domain train (fit)"),
    ("indonesia", "indonesia/labels.csv", "val", "never seen"),
)


def best_threshold(sweep: list[dict]) -> dict:
    return max(sweep, key=lambda r: r["f1"])


def pooled_sweep(results: list[dict]) -> list[dict]:
    """Precision/recall/F1 over thresholds with the counts of several sets added up."""
    out = []
    for rows in zip(*(r["threshold_sweep_counts"] for r in results)):
        tp, fp, fn = (sum(r[k] for r in rows) for k in ("tp", "fp", "fn"))
        p, r = tp / max(1, tp + fp), tp / max(1, tp + fn)
        out.append({"threshold": rows[0]["threshold"], "precision": p, "recall": r, "f1": 2 * p * r / max(1e-12, p + r)})
    return out


def main() -> None:
    from tlr.datasets import filter_split, read_dataset
    from tlr.detector.runtime import DetectorRuntime
    from tlr.eval.detection import evaluate_detector

    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("--model", default=str(ROOT / "src" / "tlr" / "models" / "detector.onnx"))
    ap.add_argument("--name", default="shipped", help="results file suffix")
    ap.add_argument("--threads", type=int, default=2)
    ap.add_argument("--score-threshold", type=float, default=None, help="operating point (default: the model's)")
    ap.add_argument("--pyramid", type=float, nargs="*", default=None,
                    help="further whole-frame scales (default: the model's detect.pyramid; none: --pyramid)")
    ap.add_argument("--verifier", default="auto",
                    help="auto (the shipped verifier with the shipped detector) | none | an ONNX file")
    args = ap.parse_args()
    if not DATA.is_dir():
        sys.exit(f"error: {DATA} not found (the shared data sets)")
    det = DetectorRuntime(args.model, threads=args.threads, pyramid=args.pyramid, verifier=args.verifier)
    thr = det.score_threshold if args.score_threshold is None else args.score_threshold
    rows = []
    for name, labels, split, kind in SETS:
        samples = filter_split(read_dataset(DATA / labels), split)
        t = time.time()
        r = evaluate_detector(lambda im: det(im, score_threshold=0.05), samples, score_threshold=thr)
        b = best_threshold(r["threshold_sweep"])
        rows.append({"set": name, "kind": kind, "images": len(samples), "lights": r["tp"] + r["fn"],
                     **{k: r[k] for k in ("precision", "recall", "f1", "ap50", "ap", "state_accuracy", "tp", "fp", "fn")},
                     "recall_by_height": r["recall_by_height"], "boxes_by_height": r["boxes_by_height"],
                     "matched_iou_by_height": r.get("matched_iou_by_height"),
                     "best_threshold": b, "threshold_sweep": r["threshold_sweep"],
                     "threshold_sweep_counts": r["threshold_sweep_counts"], "seconds": round(time.time() - t, 1)})
        print(f"{name:14s} P {r['precision']:.3f} R {r['recall']:.3f} F1 {r['f1']:.3f} AP50 {r['ap50']:.3f} "
              f"best F1 {b['f1']:.3f} at {b['threshold']:.2f}", flush=True)

    def pooled_f1(kind: str) -> float:
        sel = [r for r in rows if r["kind"] == kind]
        tp, fp, fn = (sum(r[k] for r in sel) for k in ("tp", "fp", "fn"))
        p, rc = tp / max(1, tp + fp), tp / max(1, tp + fn)
        return 2 * p * rc / max(1e-12, p + rc)

    never = [r for r in rows if r["kind"] == "never seen"]
    sweep = pooled_sweep(never)
    chosen = best_threshold(sweep)
    summary = {"in_domain_val_f1": pooled_f1("in-domain val"), "never_seen_f1": pooled_f1("never seen")}
    summary["domain_gap"] = summary["in_domain_val_f1"] - summary["never_seen_f1"]
    summary["never_seen_best_threshold"] = chosen
    verifier = str(det.verifier.path) if det.verifier else None
    out = {"model": str(args.model), "pyramid": list(det.pyramid), "verifier": verifier, "machine": describe(), "date": time.strftime("%Y-%m-%d"),
           "score_threshold": thr, "command": "python benchmarks/cross_domain.py " + " ".join(sys.argv[1:]),
           "sets": rows, "summary": summary}
    res = ROOT / "benchmarks" / "results"
    res.mkdir(parents=True, exist_ok=True)
    (res / f"cross_domain_{args.name}.json").write_text(json.dumps(out, indent=1))
    lines = [f"# Cross-domain detection: `{Path(args.model).name}` ({args.name})", "",
             f"Machine: {describe()}; {out['date']}", f"Command: `{out['command']}`",
             f"Operating point: score >= {thr:.2f}; IoU >= 0.5; pyramid: {list(det.pyramid) or 'none'}; verifier: "
             f"{Path(verifier).name if verifier else 'none'}" + (f" (scores are the fused {det.verifier.fusion.describe()}; "
                                                                 f"{det.verifier.zoom.describe()})" if verifier else ""), "",
             "| set | kind | images | lights | P | R | F1 | AP50 | state acc. | R < 16 px | R 16-32 | R > 32 | best F1 (threshold) |",
             "|---|---|---|---|---|---|---|---|---|---|---|---|---|"]
    fmt = lambda v: "-" if v is None else f"{v:.3f}"
    for r in rows:
        h = r["recall_by_height"]
        lines.append(f"| {r['set']} | {r['kind']} | {r['images']} | {r['lights']} | {r['precision']:.3f} | "
                     f"{r['recall']:.3f} | **{r['f1']:.3f}** | {r['ap50']:.3f} | {fmt(r['state_accuracy'])} | "
                     f"{fmt(h['<16'])} | {fmt(h['16-32'])} | {fmt(h['>32'])} | "
                     f"{r['best_threshold']['f1']:.3f} ({r['best_threshold']['threshold']:.2f}) |")
    lines += ["", f"In-domain val F1 (pooled) **{summary['in_domain_val_f1']:.3f}**, never-seen F1 "
              f"**{summary['never_seen_f1']:.3f}**, domain gap **{summary['domain_gap']:.3f}**.",
              f"Best operating point on the never-seen sets: score >= {chosen['threshold']:.2f} "
              f"(F1 {chosen['f1']:.3f}, P {chosen['precision']:.3f}, R {chosen['recall']:.3f})."]
    iou = [r for r in rows if r.get("matched_iou_by_height")]
    if iou:
        lines += ["", "Median IoU of matched boxes by box height (box definition at every scale):", "",
                  "| set | < 16 px | 16-32 | 32-64 | 64-128 | > 128 |", "|---|---|---|---|---|---|"]
        for r in iou:
            m = r["matched_iou_by_height"]
            lines.append(f"| {r['set']} | " + " | ".join(fmt(m.get(k)) for k in ("<16", "16-32", "32-64", "64-128", ">128")) + " |")
    (res / f"cross_domain_{args.name}.md").write_text("\n".join(lines) + "\n")
    print("\n".join(lines))


if __name__ == "__main__":
    main()
