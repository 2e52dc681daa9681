"""Does MSER box correction (paper 2.4, Fig. 5) improve box IoU on real data?

The shipped detector runs on the val images of DTLD and Apollo; every detection that matches a
ground-truth light (IoU >= 0.3) is corrected by ``tlr.recognition.mser.mser_correct`` and its IoU
with the ground truth is compared before and after.

    python benchmarks/mser_correction.py
"""

from __future__ import annotations

import json
import sys
from pathlib import Path

import numpy as np

sys.path.insert(0, str(Path(__file__).parent))
from _machine import describe  # noqa: E402

from tlr.boxes import iou_matrix  # noqa: E402
from tlr.datasets import filter_split, read_dataset  # noqa: E402
from tlr.detector.runtime import DetectorRuntime  # noqa: E402
from tlr.io.files import read_image  # noqa: E402
from tlr.recognition.mser import MserConfig, mser_correct  # noqa: E402

ROOT = Path(__file__).resolve().parents[1]
SHARED = ROOT.parent / "shared" / "data"


def main():
    det = DetectorRuntime(threads=2)
    cfg = MserConfig(enabled=True)
    rows = {}
    for name in ("dtld", "apollo"):
        before, after = [], []
        for s in filter_split(read_dataset(SHARED / name / "labels.csv"), "val"):
            if not len(s.boxes):
                continue
            img = read_image(s.image)
            d = det(img)
            if not len(d):
                continue
            ious = iou_matrix(d.xyxy, s.boxes)
            for i in range(len(d)):
                j = int(ious[i].argmax())
                if ious[i, j] < 0.3:
                    continue
                fixed = mser_correct(img, d.xyxy[i], cfg)
                before.append(float(ious[i, j]))
                after.append(float(iou_matrix(fixed[None], s.boxes[j:j + 1])[0, 0]))
        b, a = np.array(before), np.array(after)
        rows[name] = {"boxes": len(b), "mean_iou_before": float(b.mean()), "mean_iou_after": float(a.mean()),
                      "improved": float((a > b + 1e-6).mean()), "worsened": float((a < b - 1e-6).mean()),
                      "iou50_before": float((b >= 0.5).mean()), "iou50_after": float((a >= 0.5).mean())}
        r = rows[name]
        print(f"{name}: {r['boxes']} boxes, mean IoU {r['mean_iou_before']:.3f} -> {r['mean_iou_after']:.3f}, "
              f"IoU>=0.5 {r['iou50_before']:.3f} -> {r['iou50_after']:.3f}, improved {r['improved']:.2f}, worsened {r['worsened']:.2f}")
    lines = ["# MSER box correction on real data", "", f"Machine: {describe()}", "Command: `python benchmarks/mser_correction.py`",
             "", "Detections of the shipped model on the val images, matched to ground truth at IoU >= 0.3, "
             "before and after `mser_correct` (default `MserConfig`, enabled).", "",
             "| set | boxes | mean IoU before | after | IoU >= 0.5 before | after | improved | worsened |",
             "|---|---|---|---|---|---|---|---|"]
    for n, r in rows.items():
        lines.append(f"| {n} val | {r['boxes']} | {r['mean_iou_before']:.3f} | {r['mean_iou_after']:.3f} | "
                     f"{r['iou50_before']:.3f} | {r['iou50_after']:.3f} | {r['improved']:.2f} | {r['worsened']:.2f} |")
    out = ROOT / "benchmarks" / "results"
    (out / "mser_correction.md").write_text("\n".join(lines) + "\n")
    (out / "mser_correction.json").write_text(json.dumps(rows, indent=1))


if __name__ == "__main__":
    main()
