"""Flashing lights: synthetic 1280x720 drives where every intersection flashes (yellow,
sometimes red); the share of light-frames, on lights followed for at least 2.5 s, that the
pipeline reports as flashing, and the states it reports for them (the real detector). Then, per
ground-truth flashing light, the ids the pipeline gave it and the share of its frames reported
flashing after its first two seconds, with a detector that is blind in the dark phases (the
ground truth's lit boxes only: a real detector often misses a dark head), with the lost-target
memory and the dark hold on and off, and the share of its dark-phase frames (after its first
two seconds) on which it is reported at all.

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
    blind = [per_light(seed, lost, hold) for seed in (31, 32, 33) for lost, hold in ((True, True), (True, False),
                                                                                     (False, False))]
    lines = ["# Flashing lights with the real detector", "", f"Machine: {describe()}", "Command: `python benchmarks/flashing.py`",
             "", "Synthetic 1280x720 drives, every intersection flashing (0.6-1.6 s period); light-frames of lights "
             "tracked for >= 75 frames (2.5 s).", "", "| seed | light-frames | reported flashing | states when flashing | states otherwise |",
             "|---|---|---|---|---|"]
    for r in rows:
        lines.append(f"| {r['seed']} | {r['light_frames']} | {100 * r['flashing_share']:.0f} % | {r['states_when_flashing']} | {r['states_when_not']} |")
    lines += ["", "## A detector blind in the dark phases, per flashing light", "",
              "Ground-truth lit boxes only (dark heads never detected); per ground-truth light seen on >= 75 frames: "
              "the pipeline's ids on it (the nearest reported light within one box height of it), the share of its "
              "matched frames after its first 2 s reported flashing, the share of its dark-phase frames after its "
              "first 2 s on which it is reported at all; GREEN reported on it (never right: these lights flash "
              "yellow or red).", "",
              "| seed | lost memory | dark hold | flashing lights | ids per light (mean, max) | reported flashing after 2 s "
              "| reported in dark phases after 2 s | GREEN frames |",
              "|---|---|---|---|---|---|---|---|"]
    for r in blind:
        lines.append(f"| {r['seed']} | {'on' if r['lost'] else 'off'} | {'on' if r['hold'] else 'off'} | {r['lights']} | "
                     f"{r['ids_mean']:.2f}, {r['ids_max']} | {100 * r['flashing_share']:.0f} % | "
                     f"{100 * r['dark_share']:.0f} % | {r['green_frames']} |")
    (ROOT / "benchmarks" / "results" / "flashing.md").write_text("\n".join(lines) + "\n")
    (ROOT / "benchmarks" / "results" / "flashing.json").write_text(json.dumps({"real_detector": rows,
                                                                              "blind_in_dark": blind}, indent=1))


class LitOnly:
    """The ground truth's boxes of lit lights, by frame index order of calls (every-frame mode)."""

    backend = "ground truth, lit boxes only"

    def __init__(self, samples):
        import numpy as np
        from tlr.types import Detections
        self.table = []
        for s in samples:
            keep = [k for k, st in enumerate(s.states) if LightState(int(st)) is not LightState.OFF]
            probs = np.zeros((len(keep), 4), np.float32)
            for i, k in enumerate(keep):
                probs[i, LightState(int(s.states[k])).detector_class()] = 1.0
            self.table.append(Detections(s.boxes[keep].reshape(-1, 4), score=np.full(len(keep), 0.9),
                                         data={"class_probs": probs}))
        self.frames = {}

    def __call__(self, frame):
        import hashlib
        key = hashlib.sha1(frame[::7, ::7].tobytes()).hexdigest()
        return self.table[self.frames[key]]


def per_light(seed: int, lost: bool, hold: bool) -> dict:
    import dataclasses
    import hashlib

    import numpy as np

    from tlr.boxes import centre_distance
    from tlr.datasets import read_dataset
    from tlr.io.files import read_image

    folder = CACHE / f"flash_{seed}"
    samples = read_dataset(folder / "labels.csv")
    det = LitOnly(samples)
    for k, s in enumerate(samples):
        det.frames[hashlib.sha1(read_image(s.image)[::7, ::7].tobytes()).hexdigest()] = k
    cfg = PipelineConfig()
    cfg = dataclasses.replace(cfg, lost=dataclasses.replace(cfg.lost, enabled=lost),
                              dark_hold=dataclasses.replace(cfg.dark_hold, enabled=hold))
    out = []
    Pipeline(cfg, det).run(FolderSource(folder / "frames"), out.append)
    frames_of: dict[int, list[int]] = {}
    for k, s in enumerate(samples):
        for tid in s.track_ids:
            frames_of.setdefault(int(tid), []).append(k)
    ids_per, flashing, dark, green = [], [], [], 0
    for tid, ks in frames_of.items():
        if len(ks) < 75 or not any(samples[k].flashing[list(samples[k].track_ids).index(tid)] for k in ks):
            continue
        ids, first = set(), None
        for k in ks:
            s, r = samples[k], out[k]
            mine = [int(t) == tid for t in s.track_ids]
            gt = s.boxes[mine]
            is_dark = LightState(int(s.states[mine][0])) is LightState.OFF
            d = centre_distance(gt, r.lights.xyxy)[0] if len(r.lights) else np.zeros(0)
            j = int(d.argmin()) if len(d) else -1
            found = j >= 0 and d[j] <= max(float(gt[0, 3] - gt[0, 1]), 2.0)
            if is_dark and first is not None and r.t - first > 2.0:
                dark.append(found)
            if not found:
                continue
            ids.add(int(r.lights.track_id[j]))
            first = r.t if first is None else first
            green += int(LightState(int(r.lights.state[j])) is LightState.GREEN)
            if r.t - first > 2.0:
                flashing.append(bool(r.lights.flashing[j]))
        if ids:
            ids_per.append(len(ids))
    row = {"seed": seed, "lost": lost, "hold": hold, "dark_share": float(np.mean(dark)) if dark else 0.0,
           "lights": len(ids_per), "ids_mean": float(np.mean(ids_per)) if ids_per else 0.0,
           "ids_max": max(ids_per, default=0), "flashing_share": float(np.mean(flashing)) if flashing else 0.0,
           "green_frames": green}
    print(row, flush=True)
    return row


if __name__ == "__main__":
    main()
