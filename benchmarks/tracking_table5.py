"""Reproduce the paper's Table 5 (ICFT channel ablation) plus OpenCV CSRT / KCF / MOSSE, on the
real runs of ../shared/data/udacity_site and on synthetic sequences with exact ground truth,
and measure ICFT's speed for 1 and 5 targets on 1280x720 frames.

    python benchmarks/tracking_table5.py [--quick]

Writes benchmarks/results/tracking_table5.{md,json}.
"""

from __future__ import annotations

import argparse
import json
import sys
import time
from pathlib import Path

import numpy as np

sys.path.insert(0, str(Path(__file__).parent))
from _machine import describe  # noqa: E402

from tlr.datasets import read_dataset  # noqa: E402
from tlr.eval.tracking import evaluate_tracking  # noqa: E402
from tlr.synth.generator import SynthConfig, write_synth  # noqa: E402
from tlr.tracking.icft import ICFT, ICFTConfig  # noqa: E402

ROOT = Path(__file__).resolve().parents[1]
SHARED = ROOT.parent / "shared" / "data"
CACHE = ROOT / "benchmarks" / ".cache"
PAPER = {"hog": (10.4, 4.954, 0.528, 0.307), "hsv": (200.8, 4.480, 0.565, 0.342), "lbp": (59.8, 4.667, 0.539, 0.321),
         "hsv+hog": (10.7, 4.268, 0.573, 0.348), "lbp+hog": (7.8, 4.711, 0.530, 0.314), "hsv+lbp": (52.5, 4.393, 0.567, 0.344)}
# Synthetic conditions: (name, config overrides)
SYNTH = [("approach", dict(speed_mps=(12.0, 16.0), vibration_deg=0.1, occlusion_prob=0.0)),
         ("vibration", dict(speed_mps=(6.0, 9.0), vibration_deg=0.6, pan_deg=5.0, occlusion_prob=0.0)),
         ("occlusion", dict(speed_mps=(8.0, 12.0), occlusion_prob=0.6))]
TRACKERS = [("icft", c) for c in ("hog", "hsv", "lbp", "hsv+hog", "lbp+hog", "hsv+lbp")] + [(t, None) for t in ("csrt", "kcf", "mosse")]


def synthetic_sets(frames: int) -> list[tuple[str, Path]]:
    out = []
    for i, (name, kw) in enumerate(SYNTH):
        folder = CACHE / f"synth_{name}_{frames}"
        if not (folder / "labels.csv").exists():
            write_synth(SynthConfig(frames=frames, seed=500 + i, **kw), folder)
        out.append((name, folder))
    return out


def speed(targets: int, updates: int = 300) -> float:
    from tlr.synth.generator import generate
    gen = list(generate(SynthConfig(frames=8, seed=9)))
    frames = [g[1] for g in gen]
    boxes = [b for b in gen[0][2] if b[3] - b[1] >= 6][:targets]
    while len(boxes) < targets:
        boxes.append([600 + 30 * len(boxes), 300, 612 + 30 * len(boxes), 330])
    filters = [ICFT(frames[0], np.array(b), config=ICFTConfig(), rng=np.random.default_rng(k)) for k, b in enumerate(boxes)]
    for f in filters:
        f.update(frames[1])
    t = time.perf_counter()
    for i in range(updates):
        for f in filters:
            f.update(frames[i % len(frames)])
    return updates / (time.perf_counter() - t)


def main() -> None:
    ap = argparse.ArgumentParser()
    ap.add_argument("--quick", action="store_true", help="short synthetic sequences")
    ap.add_argument("--min-height", type=float, default=6.0, help="skip lights first seen shorter than this (px)")
    args = ap.parse_args()
    sets = []
    if (SHARED / "udacity_site").exists():
        sets.append(("udacity_site (real)", read_dataset(SHARED / "udacity_site" / "labels.csv")))
    for name, folder in synthetic_sets(60 if args.quick else 150):
        sets.append((f"synthetic {name}", read_dataset(folder / "labels.csv")))
    results = {}
    for set_name, samples in sets:
        for tracker, ch in TRACKERS:
            label = f"icft {ch}" if ch else tracker
            r = evaluate_tracking(samples, tracker=tracker, channels=tuple(ch.split("+")) if ch else ("hsv",),
                                  min_height=args.min_height)
            r.pop("per_sequence")
            results.setdefault(set_name, {})[label] = r
            print(f"{set_name:26s} {label:14s} IoU {r['mean_iou']:.3f} AUC {r['auc']:.3f} "
                  f"err {r['centre_error']:6.2f}px fps {r['fps']:7.0f} ({r['sequences']} seqs)", flush=True)
    s1, s5 = speed(1), speed(5)
    print(f"ICFT hsv+lbp on 1280x720: {s1:.0f} updates/s with 1 target, {s5:.0f} frames/s with 5 targets")
    lines = ["# Table 5 reproduced: ICFT channel ablation and OpenCV trackers", "",
             f"Machine: {describe()}", f"Command: `python benchmarks/tracking_table5.py{' --quick' if args.quick else ''}`",
             f"Protocol: `tlr eval tracking` (paper 3.3): each light initialised from its first ground-truth box, "
             f"tracked without re-detection; lights first seen shorter than {args.min_height:g} px skipped. "
             "FPS = tracker updates per second of the tracker alone (one target).", ""]
    lines += [f"ICFT hsv+lbp speed on 1280x720 frames: **{s1:.0f} updates/s** (1 target), **{s5:.0f} frames/s** (5 targets).", ""]
    for set_name, rs in results.items():
        n = next(iter(rs.values()))
        lines += [f"## {set_name} ({n['sequences']} light sequences, {n['frames']} frames)", "",
                  "| tracker | FPS | centre error (px) | mean IoU | AUC | paper FPS | paper error | paper IoU | paper AUC |",
                  "|---|---|---|---|---|---|---|---|---|"]
        for label, r in rs.items():
            p = PAPER.get(label.replace("icft ", "")) if label.startswith("icft") else None
            ps = " | ".join(f"{v}" for v in p) if p else "- | - | - | -"
            lines.append(f"| {label} | {r['fps']:.0f} | {r['centre_error']:.2f} | {r['mean_iou']:.3f} | {r['auc']:.3f} | {ps} |")
        lines.append("")
    out = ROOT / "benchmarks" / "results"
    out.mkdir(parents=True, exist_ok=True)
    (out / "tracking_table5.md").write_text("\n".join(lines))
    (out / "tracking_table5.json").write_text(json.dumps({"machine": describe(), "speed_1": s1, "speed_5": s5,
                                                          "results": results}, indent=1))
    print(f"wrote {out / 'tracking_table5.md'}")


if __name__ == "__main__":
    main()
