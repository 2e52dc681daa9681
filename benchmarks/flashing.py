"""Flashing lights with the real detector: synthetic 1280x720 drives where every intersection
flashes (yellow, sometimes red); the share of light-frames, on lights followed for at least
2.5 s, that the pipeline reports as flashing, and the states it reports for them.

    python benchmarks/flashing.py
"""

from __future__ import annotations

import json
import sys
from collections import Counter
from pathlib import Path

sys.path.insert(0, str(Path(__file__).parent))
from _machine import describe  # noqa: E402

from tlr.io.sources import FolderSource  # noqa: E402
from tlr.pipeline.config import PipelineConfig  # noqa: E402
from tlr.pipeline.run import make_detector  # noqa: E402
from tlr.pipeline.runner import Pipeline  # noqa: E402
from tlr.synth.generator import SynthConfig, write_synth  # noqa: E402
from tlr.types import LightState  # noqa: E402

ROOT = Path(__file__).resolve().parents[1]
CACHE = ROOT / "benchmarks" / ".cache"


def main():
    cfg = PipelineConfig()
    det = make_detector(cfg)
    rows = []
    for seed in (31, 32, 33):
        folder = CACHE / f"flash_{seed}"
        if not (folder / "labels.csv").exists():
            write_synth(SynthConfig(frames=300, seed=seed, flashing_prob=1.0, speed_mps=(4.0, 7.0)), folder)
        out = []
        Pipeline(cfg, det).run(FolderSource(folder / "frames"), out.append)
        old = [(bool(f), LightState(int(s)).label) for r in out
               for f, s, a in zip(r.lights.flashing, r.lights.state, r.lights.data["age"]) if a >= 75]
        share = sum(f for f, _ in old) / max(1, len(old))
        rows.append({"seed": seed, "light_frames": len(old), "flashing_share": share,
                     "states_when_flashing": dict(Counter(s for f, s in old if f)),
                     "states_when_not": dict(Counter(s for f, s in old if not f))})
        print(rows[-1])
    lines = ["# Flashing lights with the real detector", "", f"Machine: {describe()}", "Command: `python benchmarks/flashing.py`",
             "", "Synthetic 1280x720 drives, every intersection flashing (0.6-1.6 s period); light-frames of lights "
             "tracked for >= 75 frames (2.5 s).", "", "| seed | light-frames | reported flashing | states when flashing | states otherwise |",
             "|---|---|---|---|---|"]
    for r in rows:
        lines.append(f"| {r['seed']} | {r['light_frames']} | {100 * r['flashing_share']:.0f} % | {r['states_when_flashing']} | {r['states_when_not']} |")
    (ROOT / "benchmarks" / "results" / "flashing.md").write_text("\n".join(lines) + "\n")
    (ROOT / "benchmarks" / "results" / "flashing.json").write_text(json.dumps(rows, indent=1))


if __name__ == "__main__":
    main()
