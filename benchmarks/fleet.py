"""`tlr batch` throughput on this machine: recording-minutes processed per wall-minute, in this
process (one after the other) and on a local Ray with 1 and 2 workers (one CPU a task), and
Ray's own costs (starting the local cluster; a worker's first task, which loads the models,
against its later ones).

    python benchmarks/fleet.py [--clips 4] [--frames 150]

Writes benchmarks/results/fleet.{md,json}.
"""

from __future__ import annotations

import argparse
import json
import os
import shutil
import sys
import tempfile
import time
from pathlib import Path

sys.path.insert(0, str(Path(__file__).parent))
from _machine import describe  # noqa: E402

from tlr.batch import BatchOptions, run_batch  # noqa: E402
from tlr.synth.generator import SynthConfig, write_synth  # noqa: E402

ROOT = Path(__file__).resolve().parents[1]
CACHE = ROOT / "benchmarks" / ".cache"


def clips(n: int, frames: int) -> Path:
    folder = CACHE / f"fleet_{n}x{frames}"
    if len(list(folder.glob("*.mp4"))) == n:
        return folder
    folder.mkdir(parents=True, exist_ok=True)
    for seed in range(n):
        out = CACHE / f"fleet_src_{seed}_{frames}"
        if not list(out.glob("*.mp4")):
            write_synth(SynthConfig(frames=frames, seed=100 + seed), out, video=True)
        shutil.copy(next(out.glob("*.mp4")), folder / f"drive{seed}.mp4")
    return folder


def timed(folder: Path, ray_cpus: int | None) -> dict:
    out = Path(tempfile.mkdtemp(prefix="tlr-fleet-"))
    try:
        start = None
        if ray_cpus:
            import ray

            os.environ["RAY_USAGE_STATS_ENABLED"] = "0"
            t = time.perf_counter()
            ray.init(num_cpus=ray_cpus, include_dashboard=False, log_to_driver=False, configure_logging=False)
            start = time.perf_counter() - t
        t = time.perf_counter()
        s = run_batch([str(folder)], out, BatchOptions(video=False), ray_address="auto" if ray_cpus else None)
        wall = time.perf_counter() - t
        if ray_cpus:
            import ray

            ray.shutdown()
        minutes = s["totals"]["duration_s"] / 60
        return {"engine": f"ray, {ray_cpus} worker(s)" if ray_cpus else "in-process", "recordings": s["totals"]["done"],
                "recording_min": round(minutes, 3), "wall_s": round(wall, 2), "ray_start_s": None if start is None else round(start, 2),
                "throughput": round(minutes / (wall / 60), 3),
                "per_recording_s": [r["frames"] / r["fps"] if r["fps"] else None for r in s["recordings"]]}
    finally:
        shutil.rmtree(out, ignore_errors=True)


def main():
    ap = argparse.ArgumentParser()
    ap.add_argument("--clips", type=int, default=4)
    ap.add_argument("--frames", type=int, default=150)
    args = ap.parse_args()
    folder = clips(args.clips, args.frames)
    import subprocess

    probe = ("import time; t = time.perf_counter(); from tlr.batch import _models; "
             "from tlr.pipeline.config import PipelineConfig; _models(PipelineConfig()); print(time.perf_counter() - t)")
    load_s = float(subprocess.run([sys.executable, "-c", probe], capture_output=True, text=True, check=True).stdout.split()[-1])
    rows = [timed(folder, None), timed(folder, 1), timed(folder, 2)]
    for r in rows:
        print(r, flush=True)
    base = rows[0]
    lines = ["# `tlr batch` throughput", "", f"Machine: {describe()}", f"Command: `python benchmarks/fleet.py --clips {args.clips} --frames {args.frames}`", "",
             f"{args.clips} synthetic 1280x720 drives of {args.frames} frames (30 fps), every-frame mode, no video written; "
             "throughput = recording-minutes per wall-minute (over the whole batch, model loading included).", "",
             "| engine | recordings | recording-minutes | wall s | Ray start s | throughput | speed-up |", "|---|---|---|---|---|---|---|"]
    for r in rows:
        lines.append(f"| {r['engine']} | {r['recordings']} | {r['recording_min']:.2f} | {r['wall_s']:.1f} | "
                     f"{'-' if r['ray_start_s'] is None else r['ray_start_s']} | {r['throughput']:.2f} | {r['throughput'] / base['throughput']:.2f} |")
    lines += ["", f"Loading the models (detector and state classifier, OpenVINO compile included) in a fresh process, "
              f"which every worker does once: {load_s:.2f} s."]
    (ROOT / "benchmarks" / "results" / "fleet.md").write_text("\n".join(lines) + "\n")
    (ROOT / "benchmarks" / "results" / "fleet.json").write_text(json.dumps({"machine": describe(), "rows": rows,
                                                                           "model_load_s": load_s}, indent=1))
    print("wrote benchmarks/results/fleet.md")


if __name__ == "__main__":
    main()
