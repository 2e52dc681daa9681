"""Why the head is anchor-free: a measurement on the label files, no training needed.

For every ground-truth box at the network's input scale (1024x576 letterbox), count the positive
cells our assignment gives it, and check an anchor-based alternative: nine YOLO-style anchors
fitted by k-means (1 - IoU distance) on DTLD train, matched at IoU >= 0.5 (the usual rule). A
box whose best anchor has IoU < 0.5 gets no positive from such a head. Reported per data set,
so the question "do anchors fitted on one camera serve another?" is answered with numbers.

    python benchmarks/assignment.py
"""

from __future__ import annotations

import json
import sys
from pathlib import Path

import numpy as np

sys.path.insert(0, str(Path(__file__).parent))
from _machine import describe  # noqa: E402

import torch  # noqa: E402

from tlr.datasets import filter_split, read_dataset  # noqa: E402
from tlr.detector.config import ModelConfig  # noqa: E402
from tlr.detector.data import base_scale  # noqa: E402
from tlr.detector.loss import build_targets  # noqa: E402

ROOT = Path(__file__).resolve().parents[1]
SHARED = ROOT.parent / "shared" / "data"
MODEL = ModelConfig(width=0.5, input_width=1024, input_height=576)


def scaled_wh(samples):
    out = []
    for s in samples:
        k = base_scale(s.width, s.height, MODEL)
        wh = (s.boxes[:, 2:] - s.boxes[:, :2]) * k
        out.append(wh)
    return np.concatenate(out) if out else np.zeros((0, 2))


def wh_iou(a, b):
    inter = np.minimum(a[:, None, 0], b[None, :, 0]) * np.minimum(a[:, None, 1], b[None, :, 1])
    return inter / (a[:, None].prod(2) + b[None].prod(2) - inter)


def kmeans_anchors(wh, k=9, iters=50, seed=0):
    rng = np.random.default_rng(seed)
    c = wh[rng.choice(len(wh), k, replace=False)]
    for _ in range(iters):
        assign = wh_iou(wh, c).argmax(1)
        c = np.array([np.median(wh[assign == j], 0) if (assign == j).any() else c[j] for j in range(k)])
    return c[np.argsort(c.prod(1))]


def positives_per_box(samples):
    counts = []
    for s in samples[:400]:
        k = base_scale(s.width, s.height, MODEL)
        b = s.boxes * k
        if not len(b):
            continue
        t = torch.from_numpy(np.concatenate([np.zeros((len(b), 1), np.float32), b], 1))
        shapes = [(MODEL.input_height // st, MODEL.input_width // st) for st in (8, 16, 32)]
        _, _, pos = build_targets([t], shapes, (8, 16, 32), radius=1.0)
        n = sum(len(p["b"]) for p in pos)
        counts.append(n / len(b))
    return float(np.mean(counts)) if counts else 0.0


def main():
    sets = {"dtld train": filter_split(read_dataset(SHARED / "dtld" / "labels.csv"), "train"),
            "dtld val": filter_split(read_dataset(SHARED / "dtld" / "labels.csv"), "val"),
            "apollo": read_dataset(SHARED / "apollo" / "labels.csv"),
            "udacity_site": read_dataset(SHARED / "udacity_site" / "labels.csv")}
    from tlr.synth.generator import SynthConfig, generate
    from tlr.datasets.sample import Sample
    synth = []
    for i, frame, boxes, states, *_ in generate(SynthConfig(frames=150, seed=77, mode="stills")):
        synth.append(Sample("x.jpg", 1280, 720, np.asarray(boxes, np.float32).reshape(-1, 4), np.asarray(states, np.int8)))
    sets["synthetic stills"] = synth
    anchors = kmeans_anchors(scaled_wh(sets["dtld train"]))
    rows = []
    for name, samples in sets.items():
        wh = scaled_wh(samples)
        best = wh_iou(wh, anchors).max(1)
        small = wh[:, 1] < 16
        rows.append({"set": name, "boxes": int(len(wh)), "median_h_px": float(np.median(wh[:, 1])),
                     "anchor_unmatched": float((best < 0.5).mean()),
                     "anchor_unmatched_small": float((best[small] < 0.5).mean()) if small.any() else None,
                     "anchor_free_positives_per_box": positives_per_box(samples)})
        r = rows[-1]
        print(f"{name:18s} boxes {r['boxes']:5d} median h {r['median_h_px']:5.1f}px  anchor-unmatched "
              f"{100 * r['anchor_unmatched']:5.1f}% (small {100 * (r['anchor_unmatched_small'] or 0):5.1f}%)  "
              f"anchor-free positives/box {r['anchor_free_positives_per_box']:.2f}")
    lines = ["# Head choice: anchor-free assignment vs fitted anchors", "", f"Machine: {describe()}",
             "Command: `python benchmarks/assignment.py`", "",
             "Boxes at the shipped model's input scale (1024x576 letterbox). Anchors: 9, k-means on DTLD train "
             f"(w x h px: {', '.join(f'{w:.0f}x{h:.0f}' for w, h in anchors)}); a box is unmatched when its best anchor "
             "has IoU < 0.5. Anchor-free: positive cells per box under `tlr.detector.loss` (never zero by construction).", "",
             "| set | boxes | median height px | unmatched by anchors | unmatched, boxes < 16 px | anchor-free positives per box |",
             "|---|---|---|---|---|---|"]
    for r in rows:
        s = f"{100 * r['anchor_unmatched_small']:.1f} %" if r["anchor_unmatched_small"] is not None else "-"
        lines.append(f"| {r['set']} | {r['boxes']} | {r['median_h_px']:.1f} | {100 * r['anchor_unmatched']:.1f} % | {s} | "
                     f"{r['anchor_free_positives_per_box']:.2f} |")
    out = ROOT / "benchmarks" / "results"
    (out / "assignment.md").write_text("\n".join(lines) + "\n")
    (out / "assignment.json").write_text(json.dumps({"anchors": anchors.tolist(), "rows": rows}, indent=1))
    print(f"wrote {out / 'assignment.md'}")


if __name__ == "__main__":
    main()
