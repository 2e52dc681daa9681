"""Red and amber lit together (the German "get ready"), reported as such: the state confusion on
DTLD val (the only labelled set with red+yellow heads: 11 in val, 200 in train) of what the
recogniser reports for each detected box matching a labelled light (IoU >= 0.5): the shipped
detector, its cues and the state classifier (``detector_only_output``, the per-frame reading the
tracked output smooths), with the five-class classifier and, for comparison, a four-class one.

    git show 81b6d59:src/tlr/models/classifier.onnx > runs/classifier_4class.onnx
    python benchmarks/red_yellow.py --compare runs/classifier_4class.onnx

Writes benchmarks/results/red_yellow.{md,json}.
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

ROOT = Path(__file__).resolve().parents[1]
DATA = ROOT.parent / "shared" / "data"
NAMES = ("red", "yellow", "green", "off", "red_yellow", "unknown")


def index(state) -> int:
    from tlr.types import LightState

    st = LightState(int(state))
    return {LightState.RED: 0, LightState.YELLOW: 1, LightState.GREEN: 2, LightState.OFF: 3,
            LightState.RED_YELLOW: 4}.get(st, 5)


def confusion(samples, det, classifier) -> np.ndarray:
    from tlr.eval.detection import match_image
    from tlr.io.files import read_image
    from tlr.pipeline.config import PipelineConfig
    from tlr.pipeline.recognizer import detector_only_output

    cfg = PipelineConfig()
    conf = np.zeros((5, 6), np.int64)
    for s in samples:
        frame = read_image(s.image)
        d = det(frame)
        out = detector_only_output(d, frame, cfg, classifier)
        m = match_image(out.xyxy, d.score, s.boxes, s.dontcare)
        for i, j in zip(m.tp_pred, m.tp_gt):
            t = index(s.states[j])
            if t < 5:
                conf[t, index(out.state[i])] += 1
    return conf


def main() -> None:
    from tlr.classifier.runtime import StateClassifier
    from tlr.datasets import filter_split, read_dataset
    from tlr.detector.runtime import DetectorRuntime

    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("--classifier", default=None, help="default: the shipped one")
    ap.add_argument("--compare", default=None, help="a second classifier (e.g. a four-class one) to score beside it")
    args = ap.parse_args()
    if not DATA.is_dir():
        sys.exit(f"error: {DATA} not found (the shared data sets)")
    samples = filter_split(read_dataset(DATA / "dtld" / "labels.csv"), "val")
    det = DetectorRuntime(threads=2)
    rows = {}
    for name, path in (("shipped", args.classifier), ("compare", args.compare)):
        if name == "compare" and not path:
            continue
        clf = StateClassifier(path)
        t = time.time()
        c = confusion(samples, det, clf)
        lit = c[:, :5]
        rows[name] = {"classifier": str(clf.path), "classes": clf.class_names, "confusion": c.tolist(),
                      "red_yellow_recall": float(c[4, 4] / max(1, c[4].sum())),
                      "red_yellow_precision": float(c[4, 4] / max(1, c[:, 4].sum())),
                      # as four classes (red+amber counted red): what the cue product sees
                      "stop_accuracy": float((lit[[0, 4]][:, [0, 4]].sum() + np.trace(lit[1:4, 1:4])) / max(1, c.sum())),
                      "seconds": round(time.time() - t, 1)}
        print(name, rows[name]["classes"], c.tolist(), flush=True)
    out = {"machine": describe(), "date": time.strftime("%Y-%m-%d"), "detector": str(det.path),
           "command": "python benchmarks/red_yellow.py " + " ".join(sys.argv[1:]), "rows": rows}
    res = ROOT / "benchmarks" / "results"
    (res / "red_yellow.json").write_text(json.dumps(out, indent=1))
    lines = ["# Red and amber together: state confusion on DTLD val", "", f"Machine: {out['machine']}; {out['date']}",
             f"Command: `{out['command']}`", "",
             "Detected boxes matching a labelled light (IoU >= 0.5), the per-frame state the recogniser reports "
             "(detector cues + state classifier, `detector_only_output`). Rows: labelled; columns: reported.", ""]
    for name, r in rows.items():
        lines += [f"## {name}: `{Path(r['classifier']).name}` ({len(r['classes'])} classes)", "",
                  "| labelled \\ reported | " + " | ".join(NAMES) + " |", "|---|" + "---|" * len(NAMES)]
        for k, row in enumerate(r["confusion"]):
            lines.append(f"| {NAMES[k]} | " + " | ".join(str(v) for v in row) + " |")
        lines += ["", f"red_yellow recall {r['red_yellow_recall']:.3f}, precision {r['red_yellow_precision']:.3f}; "
                      f"accuracy with red+amber counted as red {r['stop_accuracy']:.3f}.", ""]
    (res / "red_yellow.md").write_text("\n".join(lines) + "\n")
    print("\n".join(lines))


if __name__ == "__main__":
    main()
