"""Whole-system numbers (the paper's Table 6) on this CPU: live mode vs the detector-only
baseline, on ../shared/data/udacity_site and on synthetic 1280x720 sequences; the paper's t-test
over sequences (on live mode at 100 FPS offered). (Resident memory over a long run: benchmarks/memory_long_run.py.)

    python benchmarks/pipeline_speed.py
    python benchmarks/pipeline_speed.py --model runs/cand.onnx --name cand   # another detector
    python benchmarks/pipeline_speed.py --set camera_motion.enabled=false --name nocmc   # other settings

Writes benchmarks/results/pipeline.{md,json} and pipeline_threads.png (with --name:
pipeline_NAME.{md,json}, no plot).
"""

from __future__ import annotations

import argparse
import json
import resource
import sys
from pathlib import Path

import numpy as np

sys.path.insert(0, str(Path(__file__).parent))
from _machine import describe, pipeline_drive  # noqa: E402

from tlr.datasets import read_dataset  # noqa: E402
from tlr.eval.pipeline import evaluate_pipeline, save_thread_plot, t_test  # noqa: E402
from tlr.io.sources import FolderSource, FrameSource  # noqa: E402
from tlr.pipeline.config import PipelineConfig  # noqa: E402
from tlr.pipeline.run import make_detector  # noqa: E402

ROOT = Path(__file__).resolve().parents[1]
SHARED = ROOT.parent / "shared" / "data"


def rss_mb() -> float:
    with open("/proc/self/status") as f:
        for line in f:
            if line.startswith("VmRSS"):
                return int(line.split()[1]) / 1024
    return float("nan")


class Cycling(FolderSource):
    """A folder's frames decoded once and offered ``n`` times over, for long runs."""

    lazy = FrameSource.lazy   # the cached frames, not the folder's files

    def __init__(self, folder, n):
        super().__init__(folder)
        self.cache = [f for _, _, f in super().__iter__()]
        self.n = n

    def __iter__(self):
        for i in range(self.n):
            yield i, i / self.fps, self.cache[i % len(self.cache)]


def main():
    ap = argparse.ArgumentParser()
    ap.add_argument("--synth-frames", type=int, default=300)
    ap.add_argument("--model", help="detector ONNX (default: the shipped one)")
    ap.add_argument("--name", help="results file suffix (default: none, the shipped model's table)")
    ap.add_argument("--set", action="append", default=[], metavar="KEY=VALUE",
                    help="override a pipeline config field, as tlr run --set (repeatable)")
    args = ap.parse_args()
    from tlr.config import load_config
    cfg = load_config(None, PipelineConfig, args.set)
    if args.model:
        import dataclasses
        cfg = dataclasses.replace(cfg, detector=dataclasses.replace(cfg.detector, model=args.model))
    det = make_detector(cfg)
    seqs = []
    if (SHARED / "udacity_site").exists():
        seqs.append(("udacity_site", read_dataset(SHARED / "udacity_site" / "labels.csv"), SHARED / "udacity_site" / "frames"))
    for seed in (21, 22, 23, 24):
        folder = pipeline_drive(seed, args.synth_frames)
        seqs.append((f"synthetic seed {seed} (1280x720)", read_dataset(folder / "labels.csv"), folder / "frames"))
    results = {}
    for name, samples, frames in seqs:
        for mode, kw in (("live", dict(live=True, source_fps=100.0)), ("live, 30 FPS source", dict(live=True, source_fps=30.0)),
                         ("every-frame", {}), ("detector-only", dict(detector_only=True))):
            r = evaluate_pipeline(samples, frames, cfg, det, **kw)
            results.setdefault(name, {})[mode] = r
            print(f"{name:32s} {mode:13s} frames {r['frames']:4d}/{r['frames_read']:4d} FPS {r['fps']:6.1f} "
                  f"P {r['precision']:.3f} R {r['recall']:.3f} F1 {r['f1']:.3f} state {r['state_accuracy']:.3f}", flush=True)
    tests = {}
    for key in ("fps", "precision", "recall"):
        base = float(np.mean([v["detector-only"][key] for v in results.values()]))
        tests[key] = t_test([v["live"][key] for v in results.values()], base)
    peak = resource.getrusage(resource.RUSAGE_SELF).ru_maxrss / 1024
    lines = ["# Whole pipeline (paper Table 6) on this CPU", "", f"Machine: {describe()}",
             "Command: `python benchmarks/pipeline_speed.py" + (f" --model {args.model}" if args.model else "")
             + "".join(f" --set {kv}" for kv in args.set) + (f" --name {args.name}" if args.name else "") + "`", "",
             "Live: frames offered at 100 frames/s (the paper's reading rate), tracker and detector always on the newest frame (dropped "
             "frames are not scored); live, 30 FPS source: the same at a car camera's rate (what a car sees; its FPS is the source's); every-frame: detection on every 3rd frame, tracking on all; detector-only: the "
             f"baseline, detection on every frame. Detector backend: {det.backend}, 1 inference thread.", "",
             "| sequence | mode | processed / read frames | time s | FPS | precision | recall | F1 | state accuracy |",
             "|---|---|---|---|---|---|---|---|---|"]
    for name, modes in results.items():
        for mode, r in modes.items():
            lines.append(f"| {name} | {mode} | {r['frames']} / {r['frames_read']} | {r['processing_time_s']:.1f} | {r['fps']:.1f} | "
                         f"{r['precision']:.3f} | {r['recall']:.3f} | {r['f1']:.3f} | {r['state_accuracy']:.3f} |")
    lines += ["", "One-sample t-test (paper eq. 15-17) of the live pipeline's per-sequence values against the "
              "detector-only mean:", "", "| metric | live mean | mu0 (detector-only) | S | T | t_0.95(n-1) | reject H0 |", "|---|---|---|---|---|---|---|"]
    for k, t in tests.items():
        lines.append(f"| {k} | {t['mean']:.3f} | {t['mu0']:.3f} | {t['S']:.3f} | {t['T']:.2f} | {t['critical']:.3f} | {t['reject_h0']} |")
    lines += ["", f"Peak resident memory of the benchmark process: {peak:.0f} MB (a 100,000-frame run: memory.md)."]
    out = ROOT / "benchmarks" / "results"
    stem = f"pipeline_{args.name}" if args.name else "pipeline"
    (out / f"{stem}.md").write_text("\n".join(lines) + "\n")
    (out / f"{stem}.json").write_text(json.dumps({"machine": describe(), "model": args.model or "shipped",
                                                  "results": results, "t_tests": tests, "peak_rss_mb": peak},
                                                 indent=1, default=str))
    if not args.name:
        first = next(iter(results.values()))
        save_thread_plot({m: first[m] for m in ("live", "detector-only")}, out / "pipeline_threads.png")
    print(f"wrote {out / (stem + '.md')}")


if __name__ == "__main__":
    main()
