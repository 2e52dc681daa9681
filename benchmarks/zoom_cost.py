"""What the second look at big candidates (the verifier's ``zoom``) costs: the whole detect call
(detector with its pyramid, light verifier, fusion) with the shipped models, zoom on and off, side
by side on every frame (on and off alternate, so the machine's load falls on both alike).

    python benchmarks/zoom_cost.py                 # the speed benchmark's 1280x720 synthetic frame,
                                                   # and 60 images each of indonesia and DTLD val

Reports the median and 90th percentile milliseconds a call, and the windows a frame. Writes
benchmarks/results/zoom_cost.{md,json}.
"""

from __future__ import annotations

import argparse
import dataclasses
import json
import statistics
import sys
import time
from pathlib import Path

import numpy as np

sys.path.insert(0, str(Path(__file__).parent))
from _machine import describe

ROOT = Path(__file__).resolve().parents[1]
DATA = ROOT.parent / "shared" / "data"


def frames(n: int) -> dict[str, list[np.ndarray]]:
    """The frame sets timed: the synthetic 1280x720 frame of benchmarks/detector_speed.py, and
    ``n`` images of each real set that is here."""
    from detector_speed import frame

    from tlr.datasets import filter_split, read_dataset
    from tlr.io.files import read_image

    out = {"synthetic 1280x720 (detector_speed.py)": [frame()]}
    for name, labels in (("indonesia (phone photos, never seen)", "indonesia/labels.csv"),
                         ("dtld val (2048x1024)", "dtld/labels.csv")):
        if (DATA / labels).exists():
            samples = filter_split(read_dataset(DATA / labels), "val")
            step = max(1, len(samples) // n)
            out[name] = [read_image(s.image) for s in samples[::step][:n]]
    return out


def main() -> None:
    from tlr.classifier.config import Zoom
    from tlr.detector.runtime import DetectorRuntime

    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("--images", type=int, default=60, help="images of each real set")
    ap.add_argument("--repeat", type=int, default=20, help="calls of each setting on the synthetic frame")
    ap.add_argument("--threads", type=int, default=2)
    args = ap.parse_args()
    det = DetectorRuntime(threads=args.threads)
    if det.verifier is None or not det.verifier.zoom.enabled:
        sys.exit("error: the shipped verifier has no zoom to time")
    zoom = det.verifier.zoom
    rows = []
    for name, images in frames(args.images).items():
        times = {"on": [], "off": []}
        windows = []
        reps = args.repeat if len(images) == 1 else 1
        for image in images:
            det(image)   # warm: compiled windows models, caches
            for _ in range(reps):
                for setting in ("on", "off"):
                    det.verifier.zoom = zoom if setting == "on" else Zoom()
                    t = time.perf_counter()
                    det(image)
                    times[setting].append((time.perf_counter() - t) * 1000)
            det.verifier.zoom = zoom   # the windows a call opens: its big candidates, at most max_windows
            big = det.detect_only(image, zoom.min_score)
            size = np.maximum(big.xyxy[:, 2] - big.xyxy[:, 0], big.xyxy[:, 3] - big.xyxy[:, 1]) * \
                min(det.input_width / image.shape[1], det.input_height / image.shape[0])
            windows.append(int(min(zoom.max_windows, np.sum(size >= zoom.min_px))))
        q = lambda v, p: float(np.percentile(v, p))
        rows.append({"set": name, "frames": len(images), "calls_each": len(times["on"]),
                     "windows_per_frame": statistics.mean(windows),
                     **{f"{s}_median_ms": statistics.median(times[s]) for s in times},
                     **{f"{s}_p90_ms": q(times[s], 90) for s in times}})
        r = rows[-1]
        print(f"{name}: zoom on {r['on_median_ms']:.1f} ms (p90 {r['on_p90_ms']:.1f}), off {r['off_median_ms']:.1f} ms "
              f"(p90 {r['off_p90_ms']:.1f}), {r['windows_per_frame']:.1f} windows a frame", flush=True)
    out = {"machine": describe(), "date": time.strftime("%Y-%m-%d"), "threads": args.threads,
           "zoom": dataclasses.asdict(zoom), "command": "python benchmarks/zoom_cost.py " + " ".join(sys.argv[1:]),
           "rows": rows}
    res = ROOT / "benchmarks" / "results"
    res.mkdir(parents=True, exist_ok=True)
    (res / "zoom_cost.json").write_text(json.dumps(out, indent=1))
    lines = ["# The second look at big candidates: its cost", "", f"Machine: {describe()}; {out['date']}; "
             f"{args.threads} threads", f"Command: `{out['command']}`", "",
             f"The whole detect call (pyramid, verifier, fusion) with the shipped models; zoom: {zoom.describe()}. "
             "On and off alternate on every frame.", "",
             "| frames | n | calls each | windows a frame | zoom on: median / p90 ms | off: median / p90 ms |",
             "|---|---|---|---|---|---|"]
    for r in rows:
        lines.append(f"| {r['set']} | {r['frames']} | {r['calls_each']} | {r['windows_per_frame']:.1f} | "
                     f"{r['on_median_ms']:.1f} / {r['on_p90_ms']:.1f} | {r['off_median_ms']:.1f} / {r['off_p90_ms']:.1f} |")
    (res / "zoom_cost.md").write_text("\n".join(lines) + "\n")
    print("\n".join(lines))


if __name__ == "__main__":
    main()
