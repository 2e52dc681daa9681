"""Dark heads: what the shipped detector and state classifier do with traffic lights whose lamps
are all dark (issue 15, item 3), against the same scenes' lit lights. Synthetic 1280x720 stills
(the generator's dark lenses with their glint, housings with and without back plates, over its
skies, trees and buildings): every head dark (``dead_prob`` 1) or none (``dead_prob`` 0).

    python benchmarks/dark_heads.py [--images 150]

Writes benchmarks/results/dark_heads.{md,json}.
"""

from __future__ import annotations

import argparse
import json
import sys
from pathlib import Path

import numpy as np

sys.path.insert(0, str(Path(__file__).parent))
from _machine import describe  # noqa: E402

from tlr.classifier.runtime import StateClassifier  # noqa: E402
from tlr.datasets import read_dataset  # noqa: E402
from tlr.detector.runtime import DetectorRuntime  # noqa: E402
from tlr.eval.detection import evaluate_detector  # noqa: E402
from tlr.io.files import read_image  # noqa: E402
from tlr.pipeline.config import PipelineConfig  # noqa: E402
from tlr.synth.generator import SynthConfig, write_synth  # noqa: E402
from tlr.types import LightState  # noqa: E402

ROOT = Path(__file__).resolve().parents[1]
CACHE = ROOT / "benchmarks" / ".cache"


def stills(dead: float, n: int) -> list:
    folder = CACHE / f"dark_heads_{dead:g}_{n}"
    if not (folder / "labels.csv").exists():
        write_synth(SynthConfig(mode="stills", frames=n, seed=700, dead_prob=dead, flashing_prob=0.0), folder)
    return read_dataset(folder / "labels.csv")


def classifier_reads(clf: StateClassifier, samples) -> dict:
    """The classifier's reading of every ground-truth head (4 px tall or more)."""
    counts: dict[str, int] = {}
    for s in samples:
        keep = [k for k, b in enumerate(s.boxes) if b[3] - b[1] >= 4 and LightState(int(s.states[k])) is not LightState.UNKNOWN]
        if not keep:
            continue
        probs = clf(read_image(s.image), s.boxes[keep])
        for p in probs:
            name = ("red", "yellow", "green", "off")[int(np.argmax(p))]
            counts[name] = counts.get(name, 0) + 1
    return counts


def main():
    ap = argparse.ArgumentParser()
    ap.add_argument("--images", type=int, default=150)
    args = ap.parse_args()
    det = DetectorRuntime()
    clf = StateClassifier.from_config(PipelineConfig().classifier)
    rows = []
    for name, dead in (("lit heads", 0.0), ("dark heads", 1.0)):
        samples = stills(dead, args.images)
        r = evaluate_detector(lambda im: det(im, score_threshold=0.05), samples, score_threshold=det.score_threshold)
        reads = classifier_reads(clf, samples)
        rows.append({"set": name, "lights": r["tp"] + r["fn"], "precision": r["precision"], "recall": r["recall"],
                     "f1": r["f1"], "state_accuracy": r["state_accuracy"], "recall_by_height": r["recall_by_height"],
                     "classifier_reads": reads})
        print(rows[-1], flush=True)
    lines = ["# Dark heads: the shipped detector and classifier", "", f"Machine: {describe()}",
             f"Command: `python benchmarks/dark_heads.py --images {args.images}`", "",
             f"Synthetic 1280x720 stills ({args.images} a set, seed 700), every head lit or every head dark; the detector at "
             f"its operating point ({det.score_threshold:.2f}); state accuracy of matched boxes (the detector's class); "
             "the state classifier's reading of every labelled head.", "",
             "| heads | lights | P | R | F1 | R < 16 / 16-32 / > 32 px | detector's class right | classifier reads |",
             "|---|---|---|---|---|---|---|---|"]
    for r in rows:
        h = r["recall_by_height"]
        by = " / ".join("-" if h.get(k) is None else f"{h[k]:.2f}" for k in ("<16", "16-32", ">32"))
        lines.append(f"| {r['set']} | {r['lights']} | {r['precision']:.3f} | {r['recall']:.3f} | {r['f1']:.3f} | {by} | "
                     f"{r['state_accuracy']:.3f} | {r['classifier_reads']} |")
    (ROOT / "benchmarks" / "results" / "dark_heads.md").write_text("\n".join(lines) + "\n")
    (ROOT / "benchmarks" / "results" / "dark_heads.json").write_text(json.dumps({"machine": describe(), "rows": rows}, indent=1))
    print("wrote benchmarks/results/dark_heads.md")


if __name__ == "__main__":
    main()
