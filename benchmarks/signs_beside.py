"""A sign beside the head: does the state classifier read the head, or its coloured neighbour?

Street-name signs (green in the US), direction signs (blue) and white panels hang beside signal
heads, inside the classifier's crop (1.5 times the box). This paints a flat panel beside
every labelled light of the real val splits (DTLD val, Apollo val): as tall as the head, 1.5 times
as wide, one pixel away, left and right in turn, in street-name green, direction blue and white,
on the light as it is and shrunk to 8 px (a far head, where the panel outweighs the lamp);
and scores each classifier on the plain and the painted frames: accuracy (red+amber counted as
red) and how often a light that is not green is read green (the dangerous error).

    python benchmarks/signs_beside.py [--models a.onnx b.onnx]     # default: the shipped classifier

Writes benchmarks/results/signs_beside.{md,json}.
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
from tlr.datasets import filter_split, read_dataset  # noqa: E402
from tlr.io.files import read_image  # noqa: E402
from tlr.types import LightState  # noqa: E402

ROOT = Path(__file__).resolve().parents[1]
SHARED = ROOT.parent / "shared" / "data"
PANELS = {"green": (60, 140, 20), "blue": (150, 80, 10), "white": (235, 235, 235)}   # BGR


def painted(frame: np.ndarray, box: np.ndarray, colour, side: str) -> np.ndarray:
    """``frame`` with a panel as tall as ``box`` and 1.5 times as wide, 1 px to its ``side``."""
    out = frame.copy()
    x1, y1, x2, y2 = (int(round(float(v))) for v in box)
    w = max(2, int(round(1.5 * (x2 - x1))))
    a, b = (x1 - 1 - w, x1 - 1) if side == "left" else (x2 + 1, x2 + 1 + w)
    out[max(y1, 0):max(y2, 0), max(a, 0):max(b, 0)] = colour
    return out


def shrunk(frame: np.ndarray, box: np.ndarray, long_side: float) -> tuple[np.ndarray, np.ndarray]:
    """The light as it would look further away: the region around it (4 times its longer side)
    scaled so that its longer side is ``long_side`` pixels (never enlarged), and its box there."""
    import cv2

    x1, y1, x2, y2 = (float(v) for v in box)
    n = 4 * max(x2 - x1, y2 - y1)
    cx, cy = (x1 + x2) / 2, (y1 + y2) / 2
    a, b = int(max(cx - n / 2, 0)), int(max(cy - n / 2, 0))
    c, d = int(min(cx + n / 2, frame.shape[1])), int(min(cy + n / 2, frame.shape[0]))
    f = min(1.0, long_side / max(x2 - x1, y2 - y1))
    region = cv2.resize(frame[b:d, a:c], (max(1, round((c - a) * f)), max(1, round((d - b) * f))),
                        interpolation=cv2.INTER_AREA)
    return region, ((box - np.array([a, b, a, b], np.float32)) * f).astype(np.float32)


def truth_class(state: int) -> int:
    """0 red (red+amber too), 1 yellow, 2 green, 3 off."""
    s = LightState(int(state))
    return 0 if s is LightState.RED_YELLOW else s.detector_class()


def score(clf: StateClassifier, lights) -> dict:
    rows = {}
    for setting in ["plain"] + [f"{c} {s}" for c in PANELS for s in ("left", "right")]:
        right = wrong_green = n = 0
        for frame, box, t in lights:
            if setting == "plain":
                f = frame
            else:
                c, side = setting.split()
                f = painted(frame, box, PANELS[c], side)
            pred = int(np.argmax(clf(f, box[None])[0]))
            n += 1
            right += pred == t
            wrong_green += pred == 2 and t != 2
        rows[setting] = {"lights": n, "accuracy": right / max(1, n), "wrong_green": wrong_green}
    return rows


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("--models", nargs="+", default=["src/tlr/models/classifier.onnx"])
    ap.add_argument("--small", type=float, default=8.0, help="the lights also shrunk to this longer side, pixels")
    args = ap.parse_args()
    lights = []
    for name in ("dtld", "apollo"):
        for s in filter_split(read_dataset(SHARED / name / "labels.csv"), "val"):
            frame = read_image(s.image)
            for box, st in zip(s.boxes, s.states):
                if box[3] - box[1] >= 3:
                    lights.append((frame, box.astype(np.float32), truth_class(int(st))))
    small = [(*shrunk(f, b, args.small), t) for f, b, t in lights]
    results = {}
    for m in args.models:
        clf = StateClassifier(m)
        results[m] = {**score(clf, lights),
                      **{f"{k}, shrunk to {args.small:g} px": v for k, v in score(clf, small).items()}}
        print(m, results[m], flush=True)
    settings = list(next(iter(results.values())))
    lines = ["# A sign beside the head: the state classifier on painted real lights", "",
             f"Machine: {describe()}", f"Command: `python benchmarks/signs_beside.py --models {' '.join(args.models)}`", "",
             f"{len(lights)} labelled lights of DTLD val and Apollo val (at least 3 px tall), each as it is and with a "
             "flat panel beside it (as tall as the head, 1.5 times as wide, 1 px away, left or right). Accuracy with "
             "red+amber counted as red; wrong green: a light that is not green read green. The same again with each "
             f"light first shrunk (its surround area-averaged down) to a longer side of {args.small:g} px, as a far head.", "",
             "| panel | " + " | ".join(f"`{Path(m).name}` accuracy | wrong green" for m in args.models) + " |",
             "|---|" + "---|---|" * len(args.models)]
    for st in settings:
        lines.append(f"| {st} | " + " | ".join(f"{results[m][st]['accuracy']:.3f} | {results[m][st]['wrong_green']}"
                                             for m in args.models) + " |")
    out = ROOT / "benchmarks" / "results"
    (out / "signs_beside.md").write_text("\n".join(lines) + "\n")
    (out / "signs_beside.json").write_text(json.dumps({"machine": describe(), "lights": len(lights), "results": results}, indent=1))
    print("\n".join(lines))


if __name__ == "__main__":
    main()
