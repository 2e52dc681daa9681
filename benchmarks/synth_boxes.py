"""The detector alone on the pipeline benchmarks' synthetic drives, a candidate beside the shipped
pair: where the boxes the pipeline starts from go wrong, by the rendered head's height.

    python benchmarks/synth_boxes.py --model runs/rfwise75.onnx --verifier src/tlr/models/verifier.onnx --name rfwise75

Per detector, on every ``--every``-th frame of drives 21-24 (``benchmarks/identity.py``'s): the
ground-truth heads by height with the recall at IoU 0.5 and the median IoU and height ratio of
the best box on each (IoU > 0.1); and the boxes at the operating point that match no head at IoU
0.5, split by what they are:
- *misplaced*: on one head (IoU 0.1-0.5 with one), a box off or out of size;
- *bridging*: touching two or more heads, none at IoU 0.5: one box where a detector should see
  two heads standing close;
- *background*: touching no head.
And the tracker's window around each head (the pipeline's ``roi`` settings, with the verifier
where ``roi.verify`` is on, as the tracking thread runs it every frame; ``--set roi.verify=false``:
the detector alone): the share of heads whose nearest box in it is at IoU 0.5.
The pipeline's precision on the drives counts every one of these that becomes a target.

Writes benchmarks/results/synth_boxes_<name>.{md,json}.
"""

from __future__ import annotations

import argparse
import json
import sys
from pathlib import Path

import numpy as np

sys.path.insert(0, str(Path(__file__).parent))
from _machine import describe, pipeline_drive  # noqa: E402

from tlr.config import load_config  # noqa: E402

ROOT = Path(__file__).resolve().parents[1]
SEEDS = (21, 22, 23, 24)
HEIGHTS = ((0, 10), (10, 16), (16, 32), (32, None))


def height_bin(h: float) -> str:
    for lo, hi in HEIGHTS:
        if hi is None or h < hi:
            return f"{lo}-{hi} px" if hi else f">= {lo} px"
    raise AssertionError


def score_drive(detect, folder: Path, every: int, windows: dict | None = None, max_shift: float = 1.0) -> dict:
    """Counts over one drive: per height bin, the heads, those matched at IoU 0.5, the best box's
    IoU and height ratio; the unmatched boxes by kind; with ``windows`` (``detect_rois``' keyword
    arguments), per height bin the window around each head: its nearest box at IoU 0.5, no box."""
    from tlr.boxes import iou_matrix
    from tlr.datasets import read_dataset
    from tlr.io.files import read_image

    by_h = {height_bin(lo): {"heads": 0, "found": 0, "iou": [], "ratio": []} for lo, _ in HEIGHTS}
    kinds = {"misplaced": 0, "bridging": 0, "background": 0}
    win = {height_bin(lo): {"heads": 0, "found": 0, "none": 0, "iou": []} for lo, _ in HEIGHTS}
    frames = 0
    for s in read_dataset(folder / "labels.csv")[::every]:
        frame = read_image(s.image)
        d = detect(frame)
        frames += 1
        iou = iou_matrix(s.boxes, d.xyxy) if len(s.boxes) and len(d.xyxy) else np.zeros((len(s.boxes), len(d.xyxy)))
        for i, g in enumerate(s.boxes):
            h = by_h[height_bin(float(g[3] - g[1]))]
            h["heads"] += 1
            if iou.shape[1]:
                j = int(iou[i].argmax())
                h["found"] += int(iou[i, j] >= 0.5)
                if iou[i, j] > 0.1:
                    h["iou"].append(float(iou[i, j]))
                    h["ratio"].append(float((d.xyxy[j, 3] - d.xyxy[j, 1]) / (g[3] - g[1])))
        for j in range(len(d.xyxy)):
            col = iou[:, j] if iou.shape[0] else np.zeros(0)
            if col.size and col.max() >= 0.5:
                continue
            touching = int((col > 0).sum())
            kinds["bridging" if touching >= 2 else "misplaced" if col.size and col.max() > 0.1 else "background"] += 1
        if windows is not None and len(s.boxes):
            for g, found in zip(s.boxes, detect.detect_rois(frame, s.boxes, **windows)):
                w = win[height_bin(float(g[3] - g[1]))]
                w["heads"] += 1
                near = nearest_box(found.xyxy, g, max_shift)
                if near is None:
                    w["none"] += 1
                    continue
                v = float(iou_matrix(g[None], near[None])[0, 0])
                w["found"] += int(v >= 0.5)
                w["iou"].append(v)
    return {"frames": frames, "by_height": by_h, "unmatched": kinds, "windows": win}


def nearest_box(boxes: np.ndarray, head: np.ndarray, max_shift: float) -> np.ndarray | None:
    """The box whose centre is nearest the head's, within ``max_shift`` of its heights (how a
    tracker's window re-centres its target: ``roi.max_shift``), or None."""
    from tlr.boxes import centre_distance

    if not len(boxes):
        return None
    d = centre_distance(head[None], boxes)[0]
    j = int(d.argmin())
    return boxes[j] if d[j] <= max_shift * (head[3] - head[1]) else None


def summarise(drives: dict) -> dict:
    out = {"frames": sum(d["frames"] for d in drives.values()), "by_height": {}, "unmatched": {}, "windows": {},
           "unmatched_per_drive": {seed: d["unmatched"] for seed, d in drives.items()}}
    for b in drives[SEEDS[0]]["by_height"]:
        heads = sum(d["by_height"][b]["heads"] for d in drives.values())
        found = sum(d["by_height"][b]["found"] for d in drives.values())
        ious = [v for d in drives.values() for v in d["by_height"][b]["iou"]]
        ratios = [v for d in drives.values() for v in d["by_height"][b]["ratio"]]
        out["by_height"][b] = {"heads": heads, "recall_iou50": found / max(1, heads),
                               "median_iou": float(np.median(ious)) if ious else None,
                               "median_height_ratio": float(np.median(ratios)) if ratios else None}
    for b in drives[SEEDS[0]]["windows"]:
        heads = sum(d["windows"][b]["heads"] for d in drives.values())
        ious = [v for d in drives.values() for v in d["windows"][b]["iou"]]
        out["windows"][b] = {"heads": heads, "found_iou50": sum(d["windows"][b]["found"] for d in drives.values()) / max(1, heads),
                             "no_box": sum(d["windows"][b]["none"] for d in drives.values()) / max(1, heads),
                             "median_iou": float(np.median(ious)) if ious else None}
    for k in drives[SEEDS[0]]["unmatched"]:
        out["unmatched"][k] = sum(d["unmatched"][k] for d in drives.values())
    return out


def main() -> None:
    from tlr.detector.runtime import DetectorRuntime
    from tlr.pipeline.config import PipelineConfig

    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("--model", required=True, help="candidate detector ONNX")
    ap.add_argument("--verifier", default="none", help="the candidate's verifier: none | ONNX")
    ap.add_argument("--name", required=True, help="results file suffix")
    ap.add_argument("--every", type=int, default=3, help="every n-th frame of each 300-frame drive")
    ap.add_argument("--threads", type=int, default=1)
    ap.add_argument("--set", action="append", default=[], metavar="KEY=VALUE", help="a pipeline setting (roi.*)")
    args = ap.parse_args()
    pairs = {"shipped pair": DetectorRuntime(None, threads=args.threads),
             args.name: DetectorRuntime(args.model, threads=args.threads, verifier=args.verifier)}
    roi = load_config(None, PipelineConfig, args.set).roi
    windows = {"size": roi.size, "context": roi.context, "zoom": roi.zoom, "small_size": roi.small_size,
               "verify": roi.verify}
    results = {}
    for name, det in pairs.items():
        drives = {seed: score_drive(det, pipeline_drive(seed), args.every, windows, roi.max_shift) for seed in SEEDS}
        results[name] = summarise(drives)
        print(name, json.dumps(results[name]["unmatched"]))
    bins = list(results["shipped pair"]["by_height"])
    lines = ["# The detector alone on the synthetic drives", "", f"Machine: {describe()}",
             "Command: `python benchmarks/synth_boxes.py " + " ".join(sys.argv[1:]) + "`", "",
             f"Drives {', '.join(map(str, SEEDS))} (benchmarks/identity.py's), one frame in {args.every} "
             f"({results['shipped pair']['frames']} frames); candidate: `{args.model}` with verifier `{args.verifier}`.",
             "", "## Heads by height: recall at IoU 0.5, median IoU and height ratio of the best box (IoU > 0.1)", "",
             "| detector | " + " | ".join(bins) + " |", "|---|" + "---|" * len(bins)]
    for name, r in results.items():
        cells = []
        for b in bins:
            c = r["by_height"][b]
            cells.append(f"{c['recall_iou50']:.3f} ({c['median_iou'] or 0:.2f}, {c['median_height_ratio'] or 0:.2f}; "
                         f"{c['heads']})")
        lines.append(f"| {name} | " + " | ".join(cells) + " |")
    lines += ["", "Cells: recall (median IoU, median height ratio; heads).", "",
              "## Boxes at the operating point that match no head (IoU 0.5)", "",
              "| detector | misplaced | bridging | background | per drive (misplaced/bridging/background) |",
              "|---|---|---|---|---|"]
    for name, r in results.items():
        u = r["unmatched"]
        per = ", ".join(f"{s}: {d['misplaced']}/{d['bridging']}/{d['background']}" for s, d in r["unmatched_per_drive"].items())
        lines.append(f"| {name} | {u['misplaced']} | {u['bridging']} | {u['background']} | {per} |")
    lines += ["", "## The tracker's window around each head (the pipeline's `roi` settings"
              f"{', with the verifier' if roi.verify else ', no verifier'}: as the tracker runs them)", "",
              f"Window {roi.size} px, context {roi.context:g}, zoom {roi.zoom:g}; the box nearest the head's centre within "
              f"{roi.max_shift:g} of its heights (how a window re-centres a target).", "",
              "| detector | " + " | ".join(bins) + " |", "|---|" + "---|" * len(bins)]
    for name, r in results.items():
        cells = [f"{c['found_iou50']:.3f} ({c['no_box']:.3f}, {c['median_iou'] or 0:.2f})" for c in r["windows"].values()]
        lines.append(f"| {name} | " + " | ".join(cells) + " |")
    lines += ["", "Cells: the nearest box at IoU >= 0.5 (no box near, median IoU of the nearest)."]
    out = ROOT / "benchmarks" / "results" / f"synth_boxes_{args.name}"
    out.with_suffix(".md").write_text("\n".join(lines) + "\n")
    out.with_suffix(".json").write_text(json.dumps({"command": sys.argv, "machine": describe(), "every": args.every,
                                                    "results": results}, indent=1))
    print("\n".join(lines))


if __name__ == "__main__":
    main()
