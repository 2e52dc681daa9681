"""What the verifier's look in the tracker's windows (``roi.verify``) costs: ``detect_rois`` with
the shipped models and the pipeline's ``roi`` settings, verify on and off, on the same frames and
windows (one window on every labelled head, as many as a tracker holding every light would run),
on and off alternating frame by frame, so the machine's load falls on both alike.

    python benchmarks/window_verify_cost.py              # synthetic drives 21-24, one frame in 5

Reports the median and 90th percentile milliseconds a frame, and the windows a frame. Writes
benchmarks/results/window_verify_cost.{md,json}.
"""

from __future__ import annotations

import argparse
import json
import statistics
import sys
import time
from pathlib import Path

import numpy as np

sys.path.insert(0, str(Path(__file__).parent))
from _machine import describe, pipeline_drive  # noqa: E402

ROOT = Path(__file__).resolve().parents[1]
SEEDS = (21, 22, 23, 24)


def main() -> None:
    from tlr.datasets import read_dataset
    from tlr.detector.runtime import DetectorRuntime
    from tlr.io.files import read_image
    from tlr.pipeline.config import PipelineConfig

    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--every", type=int, default=5, help="one frame in this many of each drive")
    ap.add_argument("--threads", type=int, default=1)
    args = ap.parse_args()
    roi = PipelineConfig().roi
    kw = {"size": roi.size, "context": roi.context, "zoom": roi.zoom, "small_size": roi.small_size}
    det = DetectorRuntime(threads=args.threads)
    rows = []
    for seed in SEEDS:
        samples = read_dataset(pipeline_drive(seed) / "labels.csv")[:: args.every]
        work = [(read_image(s.image), s.boxes) for s in samples if len(s.boxes)]
        for img, boxes in work[:2]:   # compiled models and the window verifier's copy made before timing
            det.detect_rois(img, boxes, verify=True, **kw)
            det.detect_rois(img, boxes, **kw)
        ms = {False: [], True: []}
        for img, boxes in work:
            for verify in (False, True):
                t0 = time.perf_counter()
                det.detect_rois(img, boxes, verify=verify, **kw)
                ms[verify].append(1000 * (time.perf_counter() - t0))
        row = {"drive": seed, "frames": len(work), "windows_per_frame": float(np.mean([len(b) for _, b in work]))}
        for verify, name in ((False, "off"), (True, "on")):
            row[f"median_ms_{name}"] = statistics.median(ms[verify])
            row[f"p90_ms_{name}"] = float(np.percentile(ms[verify], 90))
        rows.append(row)
        print(row, flush=True)
    lines = ["# What the verifier in the tracker's windows costs (`roi.verify`)", "", f"Machine: {describe()}",
             "Command: `python benchmarks/window_verify_cost.py " + " ".join(sys.argv[1:]) + "`", "",
             f"`detect_rois` with the shipped models, {args.threads} thread(s), window {roi.size} px, context "
             f"{roi.context:g}, zoom {roi.zoom:g}: a window on every labelled head of one frame in {args.every} of "
             "each drive, verify off and on alternating.", "",
             "| drive | frames | windows a frame | off: median / p90 ms | on: median / p90 ms | on - off (median) |",
             "|---|---|---|---|---|---|"]
    for r in rows:
        lines.append(f"| {r['drive']} | {r['frames']} | {r['windows_per_frame']:.1f} | {r['median_ms_off']:.2f} / "
                     f"{r['p90_ms_off']:.2f} | {r['median_ms_on']:.2f} / {r['p90_ms_on']:.2f} | "
                     f"{r['median_ms_on'] - r['median_ms_off']:+.2f} |")
    out = ROOT / "benchmarks" / "results"
    (out / "window_verify_cost.md").write_text("\n".join(lines) + "\n")
    (out / "window_verify_cost.json").write_text(json.dumps({"machine": describe(), "rows": rows}, indent=1))
    print("\n".join(lines))


if __name__ == "__main__":
    main()
