"""Resident memory of the whole pipeline over a long synthetic run (issue: flat over 100,000
frames). Every-frame mode, 1280x720, the frames of a synthetic drive offered over and over (each
pass starts new targets, ends old ones and advances the track ids, as a long drive does).

    python benchmarks/memory_long_run.py [--frames 100000]

Writes benchmarks/results/memory.{md,json,png}.
"""

from __future__ import annotations

import argparse
import json
import resource
import sys
import time
from pathlib import Path

sys.path.insert(0, str(Path(__file__).parent))
from _machine import describe, pipeline_drive  # noqa: E402
from pipeline_speed import Cycling, rss_mb  # noqa: E402

from tlr.pipeline.config import PipelineConfig  # noqa: E402
from tlr.pipeline.run import make_detector  # noqa: E402
from tlr.pipeline.runner import Pipeline  # noqa: E402

ROOT = Path(__file__).resolve().parents[1]


def main():
    ap = argparse.ArgumentParser()
    ap.add_argument("--frames", type=int, default=100_000)
    ap.add_argument("--every", type=int, default=1000, help="sample resident memory every N frames")
    args = ap.parse_args()
    folder = pipeline_drive(24)
    cfg = PipelineConfig()
    det = make_detector(cfg)
    src = Cycling(folder / "frames", args.frames)
    marks, ids = [], [0]
    t0 = time.perf_counter()

    def on_result(r):
        if len(r.lights):
            ids[0] = max(ids[0], int(r.lights.track_id.max()))
        if r.index % args.every == 0 or r.index == args.frames - 1:
            marks.append((r.index, rss_mb(), len(r.lights)))
            print(f"frame {r.index:7d}  rss {marks[-1][1]:7.1f} MB  lights {len(r.lights):2d}  "
                  f"{(r.index + 1) / (time.perf_counter() - t0):6.1f} fps", flush=True)

    cache_mb = sum(f.nbytes for f in src.cache) / 2**20
    s = Pipeline(cfg, det, live=False).run(src, on_result)
    peak = resource.getrusage(resource.RUSAGE_SELF).ru_maxrss / 1024
    after_warmup = [m for i, m, _ in marks if i >= min(5000, args.frames // 10)]
    growth = max(after_warmup) - min(after_warmup) if after_warmup else float("nan")
    out = ROOT / "benchmarks" / "results"
    summary = {"machine": describe(), "frames": s.frames_processed, "wall_s": round(s.wall_s, 1), "fps": round(s.fps, 1),
               "track_ids_used": ids[0] + 1, "peak_rss_mb": round(peak, 1), "frame_cache_mb": round(cache_mb, 1), "rss_range_after_warmup_mb": round(growth, 1),
               "samples": [{"frame": i, "rss_mb": round(m, 1), "lights": n} for i, m, n in marks]}
    (out / "memory.json").write_text(json.dumps(summary, indent=1))
    import matplotlib
    matplotlib.use("Agg")
    import matplotlib.pyplot as plt
    fig, ax = plt.subplots(figsize=(7, 3.2), dpi=120)
    ax.plot([i for i, _, _ in marks], [m for _, m, _ in marks], lw=1.5)
    ax.set_xlabel("frame"); ax.set_ylabel("resident memory (MB)")
    lo = min(m for _, m, _ in marks)
    ax.set_ylim(lo * 0.9, max(m for _, m, _ in marks) * 1.1)
    ax.set_title(f"tlr run, every-frame mode, 1280x720: {s.frames_processed} frames, peak {peak:.0f} MB")
    ax.grid(alpha=0.3)
    fig.tight_layout(); fig.savefig(out / "memory.png"); plt.close(fig)
    shown = marks[:: max(1, len(marks) // 10)] + ([marks[-1]] if marks[-1] not in marks[:: max(1, len(marks) // 10)] else [])
    lines = ["# Resident memory over a long run", "", f"Machine: {describe()}",
             f"Command: `python benchmarks/memory_long_run.py --frames {args.frames}`", "",
             "Every-frame mode (detection every 3rd frame, tracking on all), 1280x720, the 300 frames of synthetic drive "
             "seed 24 offered over and over.", "",
             f"- frames processed: {s.frames_processed} in {s.wall_s:.0f} s ({s.fps:.1f} FPS)",
             f"- track ids used: {ids[0] + 1} (targets started and ended over the run)",
             f"- peak resident memory of the process: **{peak:.0f} MB**, of which {cache_mb:.0f} MB are the "
             f"{len(src.cache)} decoded frames this benchmark holds to offer them again",
             f"- resident memory range after frame {min(5000, args.frames // 10)}: {growth:.1f} MB", "",
             "| frame | resident MB | lights |", "|---|---|---|"]
    lines += [f"| {i} | {m:.1f} | {n} |" for i, m, n in shown]
    lines += ["", "![memory](memory.png)"]
    (out / "memory.md").write_text("\n".join(lines) + "\n")
    print(f"wrote {out / 'memory.md'}")


if __name__ == "__main__":
    main()
