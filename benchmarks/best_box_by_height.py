"""What a detector does with each labelled light of a set, by the light's height: the overlap of
its best box (any score >= 0.05), that box's score, and its height over the light's. Says whether
lights are missed (no box), found but scored under the operating point, or boxed wrongly (the
lamp instead of the head).

    python benchmarks/best_box_by_height.py --model runs/detector_v1.onnx --labels ../shared/data/indonesia/labels.csv

Writes benchmarks/results/best_box_<name>.md.
"""

from __future__ import annotations

import argparse
import sys
from pathlib import Path

import numpy as np

ROOT = Path(__file__).resolve().parents[1]


def main() -> None:
    from tlr.boxes import iou_matrix
    from tlr.datasets import read_dataset
    from tlr.detector.runtime import DetectorRuntime
    from tlr.io.files import read_image

    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("--model", default=str(ROOT / "src" / "tlr" / "models" / "detector.onnx"))
    ap.add_argument("--labels", default=str(ROOT.parent / "shared" / "data" / "indonesia" / "labels.csv"))
    ap.add_argument("--pyramid", type=float, nargs="*", default=None)
    ap.add_argument("--name", default="indonesia")
    args = ap.parse_args()
    det = DetectorRuntime(args.model, threads=2, pyramid=args.pyramid)
    rows = []
    for s in read_dataset(args.labels):
        if not len(s.boxes):
            continue
        d = det(read_image(s.image), score_threshold=0.05)
        iou = iou_matrix(s.boxes, d.xyxy) if len(d) else np.zeros((len(s.boxes), 0))
        for k, b in enumerate(s.boxes):
            h = float(b[3] - b[1])
            if iou.shape[1] == 0:
                rows.append((h, 0.0, 0.0, 0.0))
                continue
            j = int(iou[k].argmax())
            rows.append((h, float(iou[k, j]), float(d.score[j]), float((d.xyxy[j, 3] - d.xyxy[j, 1]) / max(h, 1e-6))))
    r = np.array(rows)
    lines = [f"# Best box per labelled light, by height: `{Path(args.model).name}` on `{args.labels}`", "",
             f"Command: `python benchmarks/best_box_by_height.py {' '.join(sys.argv[1:])}`; pyramid {list(det.pyramid)}", "",
             "| light height (image px) | lights | best box IoU >= 0.5 | IoU >= 0.3 | median score of the best box | median height ratio |",
             "|---|---|---|---|---|---|"]
    for lo, hi in ((0, 32), (32, 64), (64, 128), (128, 1e9)):
        x = r[(r[:, 0] >= lo) & (r[:, 0] < hi)]
        if len(x):
            lines.append(f"| {lo:g}-{hi:g} | {len(x)} | {np.mean(x[:, 1] >= 0.5):.2f} | {np.mean(x[:, 1] >= 0.3):.2f} | "
                         f"{np.median(x[:, 2]):.2f} | {np.median(x[:, 3]):.2f} |".replace("-1e+09", "+"))
    out = ROOT / "benchmarks" / "results" / f"best_box_{args.name}.md"
    out.write_text("\n".join(lines) + "\n")
    print("\n".join(lines))


if __name__ == "__main__":
    main()
