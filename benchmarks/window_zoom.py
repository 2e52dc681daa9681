"""How sharply should a window around a tracked light look? (``roi.zoom``)

A window is placed around every labelled light, 2 px off at random (where a tracker might put
it), at each zoom: 1.0 is the full-frame detection's scale, higher is finer, never finer than the
frame's own pixels. Its nearest box (as ``Recognizer.refine`` picks it) is scored against the
label: the share of lights found, and found with IoU >= 0.5. Lights under 16 px on the synthetic
1280x720 drives of ``pipeline_speed.py`` (every 3rd frame), and every light of the Apollo val
images (1920x1080, real); DTLD's copies here are 1024x440, at native scale already.

    python benchmarks/window_zoom.py

Writes benchmarks/results/window_zoom.{md,json}.
"""

from __future__ import annotations

import json
import sys
from pathlib import Path

import numpy as np

sys.path.insert(0, str(Path(__file__).parent))
from _machine import describe, pipeline_drive  # noqa: E402

from tlr.boxes import centre_distance, iou_matrix  # noqa: E402
from tlr.datasets import filter_split, read_dataset  # noqa: E402
from tlr.detector.runtime import DetectorRuntime  # noqa: E402
from tlr.io.files import read_image  # noqa: E402

ROOT = Path(__file__).resolve().parents[1]
SHARED = ROOT.parent / "shared" / "data"
ZOOMS = (1.0, 1.25, 1.5)


def nearest_iou(window_dets, placed: np.ndarray, truth: np.ndarray) -> float:
    """IoU with the label of the box the recognizer would take (nearest centre within one box
    height of the placed window's box); 0 when it takes none."""
    if len(window_dets) == 0:
        return 0.0
    d = centre_distance(placed[None], window_dets.xyxy)[0]
    h = np.maximum(np.maximum(window_dets.xyxy[:, 3] - window_dets.xyxy[:, 1], placed[3] - placed[1]), 2.0)
    j = int(np.argmin(d / h))
    return float(iou_matrix(window_dets.xyxy[j][None], truth[None])[0, 0]) if d[j] <= h[j] else 0.0


def measure(samples, det, rng, max_height: float | None) -> dict:
    scores = {z: [] for z in ZOOMS}
    for s in samples:
        boxes = s.boxes if max_height is None else s.boxes[(s.boxes[:, 3] - s.boxes[:, 1]) < max_height]
        if not len(boxes):
            continue
        img = read_image(s.image)
        placed = boxes + rng.uniform(-2, 2, boxes.shape).astype(np.float32)
        for z in ZOOMS:
            for found, p, t in zip(det.detect_rois(img, placed, zoom=z), placed, boxes):
                scores[z].append(nearest_iou(found, p, t))
    return {str(z): {"lights": len(v), "found": float(np.mean(np.array(v) > 0)),
                     "iou_0.5": float(np.mean(np.array(v) >= 0.5)), "mean_iou": float(np.mean(v))}
            for z, v in scores.items() if v}


def main():
    det = DetectorRuntime(threads=2)
    rng = np.random.default_rng(0)
    sets = []
    synth = []
    for seed in (21, 22, 23, 24):
        synth += read_dataset(pipeline_drive(seed) / "labels.csv")[::3]
    sets.append(("synthetic drives 21-24, lights < 16 px (1280x720)", synth, 16.0))
    if (SHARED / "apollo").exists():
        sets.append(("Apollo val (1920x1080, real)", filter_split(read_dataset(SHARED / "apollo" / "labels.csv"), "val"), None))
    rows = {}
    for name, samples, max_h in sets:
        rows[name] = measure(samples, det, rng, max_h)
        for z, r in rows[name].items():
            print(f"{name:50s} zoom {z:5s} lights {r['lights']:5d} found {r['found']:.3f} IoU>=0.5 {r['iou_0.5']:.3f}")
    lines = ["# Window zoom: how sharply a window looks at a tracked light", "", f"Machine: {describe()}",
             "Command: `python benchmarks/window_zoom.py`", "",
             "A window around each labelled light, placed 2 px off at random; its nearest box (as the recognizer "
             "picks it) against the label. Zoom 1.0 = the full-frame detection's scale; never finer than native pixels "
             "(1280x720: 1.25 and 1.5 are both native).", "",
             "| set | zoom | lights | found | found with IoU >= 0.5 | mean IoU |", "|---|---|---|---|---|---|"]
    for name, by_zoom in rows.items():
        for z, r in by_zoom.items():
            lines.append(f"| {name} | {z} | {r['lights']} | {r['found']:.3f} | {r['iou_0.5']:.3f} | {r['mean_iou']:.3f} |")
    out = ROOT / "benchmarks" / "results"
    (out / "window_zoom.md").write_text("\n".join(lines) + "\n")
    (out / "window_zoom.json").write_text(json.dumps({"machine": describe(), "results": rows}, indent=1))
    print(f"wrote {out / 'window_zoom.md'}")


if __name__ == "__main__":
    main()
