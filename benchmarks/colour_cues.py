"""Which cues tell a light's colour best, frame by frame: the lit lamp's hue (the paper's cue),
the lamp's position in the housing, the detector's class probabilities, the state classifier's
on the box's crop, and their products (``tlr.recognition.colour.light_colour`` with the cue
weights varied).

For every detected box that matches a ground-truth light (IoU >= 0.5) on the val splits (DTLD
Duesseldorf + Kassel, Apollo 00080-00099), on udacity_site (part of the detector's training
data: its detector cue is optimistic) and on synthetic 1280x720 drives, the per-frame colour of
each variant is compared with the labelled colour (red, yellow, green, off; red+yellow counts
as red; a flashing light in its dark phase is off). The synthetic lights under 10 px are also
scored on their own (a column of their own).

    python benchmarks/colour_cues.py

Writes benchmarks/results/colour_cues.{md,json}.
"""

from __future__ import annotations

import json
import sys
from pathlib import Path

import numpy as np

sys.path.insert(0, str(Path(__file__).parent))
from _machine import describe, pipeline_drive  # noqa: E402

from tlr.classifier.runtime import StateClassifier  # noqa: E402
from tlr.datasets import filter_split, read_dataset  # noqa: E402
from tlr.detector.runtime import DetectorRuntime  # noqa: E402
from tlr.eval.detection import match_image  # noqa: E402
from tlr.io.files import read_image  # noqa: E402
from tlr.recognition.colour import ColourConfig, light_colour  # noqa: E402
from tlr.types import LightState  # noqa: E402

ROOT = Path(__file__).resolve().parents[1]
SHARED = ROOT.parent / "shared" / "data"

# (hue, position, detector, classifier) exponents; None = the cue is left out
VARIANTS = {
    "hue (paper)": (1.0, 0.0, None, None),
    "position": (0.0, 1.0, None, None),
    "hue + position": (1.0, 0.5, None, None),
    "detector": (0.0, 0.0, 1.0, None),
    "detector + position": (0.0, 0.5, 1.0, None),
    "hue + detector": (1.0, 0.0, 1.0, None),
    "hue + 0.5 position + detector (before)": (1.0, 0.5, 1.0, None),
    "0.25 hue + detector (shipped before the classifier)": (0.25, 0.0, 1.0, None),
    "0.25 hue + 0.25 position + detector": (0.25, 0.25, 1.0, None),
    "0.1 hue + 0.1 position + detector": (0.1, 0.1, 1.0, None),
    "classifier": (0.0, 0.0, None, 1.0),
    "detector + classifier": (0.0, 0.0, 1.0, 1.0),
    "0.25 hue + detector + 0.5 classifier": (0.25, 0.0, 1.0, 0.5),
    "0.25 hue + detector + classifier (shipped)": (0.25, 0.0, 1.0, 1.0),
    "0.25 hue + detector + 2 classifier": (0.25, 0.0, 1.0, 2.0),
}
SMALL_PX = 10   # the synthetic lights shorter than this are also scored on their own


def sets():
    out = []
    if (SHARED / "dtld").exists():
        out.append(("DTLD val", filter_split(read_dataset(SHARED / "dtld" / "labels.csv"), "val")))
    if (SHARED / "apollo").exists():
        out.append(("Apollo val", filter_split(read_dataset(SHARED / "apollo" / "labels.csv"), "val")))
    if (SHARED / "udacity_site").exists():
        out.append(("udacity_site (train)", read_dataset(SHARED / "udacity_site" / "labels.csv")))
    synth = []
    for seed in (21, 22, 23, 24):
        synth += read_dataset(pipeline_drive(seed) / "labels.csv")[::3]
    out.append(("synthetic drives", synth))
    return out


def main():
    det = DetectorRuntime(threads=2)
    clf = StateClassifier()
    results = {}
    for name, samples in sets():
        correct = {v: 0 for v in VARIANTS}
        small = {v: 0 for v in VARIANTS}
        n = n_small = 0
        for s in samples:
            if not len(s.boxes):
                continue
            frame = read_image(s.image)
            d = det(frame)
            m = match_image(d.xyxy, d.score, s.boxes, s.dontcare)
            probs = d.data["class_probs"]
            cprobs = clf(frame, d.xyxy)
            for i, j in zip(m.tp_pred, m.tp_gt):
                truth = LightState(int(s.states[j])).detector_class()
                is_small = s.boxes[j][3] - s.boxes[j][1] < SMALL_PX
                n += 1
                n_small += int(is_small)
                for v, (wh, wp, wd, wc) in VARIANTS.items():
                    cfg = ColourConfig(hue_weight=wh, position_weight=wp, detector_weight=wd or 0.0,
                                       classifier_weight=wc or 0.0)
                    p = light_colour(frame, d.xyxy[i], probs[i] if wd else None, cfg, cprobs[i] if wc else None)
                    ok = int(int(np.argmax(p)) == truth)
                    correct[v] += ok
                    small[v] += ok * int(is_small)
        results[name] = {"matched": n, **{v: correct[v] / max(1, n) for v in VARIANTS}}
        print(name, n, " ".join(f"{v}: {results[name][v]:.3f}" for v in VARIANTS), flush=True)
        if name.startswith("synthetic"):
            key = f"{name}, < {SMALL_PX} px"
            results[key] = {"matched": n_small, **{v: small[v] / max(1, n_small) for v in VARIANTS}}
    names = list(results)
    lines = ["# Colour cues, frame by frame", "", f"Machine: {describe()}", "Command: `python benchmarks/colour_cues.py`", "",
             "Per-frame colour accuracy on detected boxes that match a labelled light (IoU >= 0.5), shipped detector at its "
             "operating point; the state classifier (`tlr.classifier`, shipped model) on the same boxes' crops. Weights are "
             "the exponents of each cue in the product (`tlr.recognition.colour`).", "",
             "| cues | " + " | ".join(f"{k} (n={results[k]['matched']})" for k in names) + " |",
             "|---|" + "---|" * len(names)]
    for v in VARIANTS:
        best = [max(results[k][u] for u in VARIANTS) for k in names]
        cells = [(f"**{results[k][v]:.3f}**" if results[k][v] == b else f"{results[k][v]:.3f}") for k, b in zip(names, best)]
        lines.append(f"| {v} | " + " | ".join(cells) + " |")
    out = ROOT / "benchmarks" / "results"
    (out / "colour_cues.md").write_text("\n".join(lines) + "\n")
    (out / "colour_cues.json").write_text(json.dumps({"machine": describe(), "variants": VARIANTS, "results": results}, indent=1))
    print(f"wrote {out / 'colour_cues.md'}")


if __name__ == "__main__":
    main()
