"""Flashing lights: synthetic 1280x720 drives where every intersection flashes (yellow,
sometimes red). Per ground-truth flashing light: the ids the pipeline gave it, the share of its
frames reported flashing after its first two seconds, the share of its dark-phase frames (after
its first two seconds) on which it is reported at all, and GREEN reported on it; with the real
detector (the camera's motion on and off; and the share of light-frames, on lights followed for
at least 2.5 s, reported flashing, with their states), and with a detector that is blind in the
dark phases (the ground truth's lit boxes only: a real detector often misses a dark head), with
the lost-target memory, the dark hold and the camera's motion on and off.

    python benchmarks/flashing.py [--model ONNX --verifier auto|none|ONNX --name SUFFIX]

Writes benchmarks/results/flashing.{md,json} (flashing_SUFFIX with --name).
"""

from __future__ import annotations

import json
import sys
from collections import Counter
from pathlib import Path

sys.path.insert(0, str(Path(__file__).parent))
from _machine import add_candidate_args, candidate_config, candidate_detector, describe, results_suffix  # noqa: E402

from tlr.io.sources import FolderSource  # noqa: E402
from tlr.pipeline.config import PipelineConfig  # noqa: E402
from tlr.pipeline.runner import Pipeline  # noqa: E402
from tlr.synth.generator import SynthConfig, write_synth  # noqa: E402
from tlr.types import LightState  # noqa: E402

ROOT = Path(__file__).resolve().parents[1]
CACHE = ROOT / "benchmarks" / ".cache"


def main():
    import argparse

    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    add_candidate_args(ap)
    args = ap.parse_args()
    base = candidate_config(args)
    det = candidate_detector(base, args)
    rows, real = [], []
    for seed in (31, 32, 33):
        for motion, resume in ((True, 1), (False, 1), (True, 2)):
            row, out = per_light(seed, True, True, motion, detector=det, base=base, resume_hits=resume)
            real.append(row)
            if not motion or resume != 1:
                continue
            old = [(bool(f), LightState(int(s)).label) for r in out
                   for f, s, a in zip(r.lights.flashing, r.lights.state, r.lights.data["age"]) if a >= 75]
            share = sum(f for f, _ in old) / max(1, len(old))
            rows.append({"seed": seed, "light_frames": len(old), "flashing_share": share,
                         "states_when_flashing": dict(Counter(s for f, s in old if f)),
                         "states_when_not": dict(Counter(s for f, s in old if not f))})
            print(rows[-1])
    blind = [per_light(seed, lost, hold, motion, base=base, resume_hits=resume)[0] for seed in (31, 32, 33)
             for lost, hold, motion, resume in ((True, True, True, 1), (True, True, True, 2), (True, True, False, 1),
                                                (True, False, True, 1), (False, False, True, 1))]
    lines = ["# Flashing lights with the real detector", "", f"Machine: {describe()}", "Command: `python benchmarks/flashing.py " + " ".join(sys.argv[1:]) + "`",
             "", "Synthetic 1280x720 drives, every intersection flashing (0.6-1.6 s period); light-frames of lights "
             "tracked for >= 75 frames (2.5 s).", "", "| seed | light-frames | reported flashing | states when flashing | states otherwise |",
             "|---|---|---|---|---|"]
    for r in rows:
        lines.append(f"| {r['seed']} | {r['light_frames']} | {100 * r['flashing_share']:.0f} % | {r['states_when_flashing']} | {r['states_when_not']} |")
    lines += ["", "## The real detector, per flashing light", "",
              "The same per-light measures as below (ids on it, flashing after its first 2 s, reported in its dark "
              f"phases, GREEN), with {'the shipped detector' if args.model is None else args.model}, the camera's motion on and off, a lost target resumed at "
              "once and after two detections.", "",
              "| seed | resume | camera motion | flashing lights | ids per light (mean, max) | reported flashing after 2 s "
              "| reported in lit phases after 2 s | reported in dark phases after 2 s | GREEN frames |",
              "|---|---|---|---|---|---|---|---|---|"]
    for r in real:
        lines.append(f"| {r['seed']} | {r['resume_hits']} | {'on' if r['motion'] else 'off'} | {r['lights']} | "
                     f"{r['ids_mean']:.2f}, {r['ids_max']} | "
                     f"{100 * r['flashing_share']:.0f} % | {100 * r['lit_share']:.0f} % | {100 * r['dark_share']:.0f} % | "
                     f"{r['green_frames']} |")
    lines += ["", "## A detector blind in the dark phases, per flashing light", "",
              "Ground-truth lit boxes only (dark heads never detected); per ground-truth light seen on >= 75 frames: "
              "the pipeline's ids on it (the nearest reported light within one box height of it), the share of its "
              "matched frames after its first 2 s reported flashing, the share of its dark-phase frames after its "
              "first 2 s on which it is reported at all (and of its lit-phase frames); GREEN reported on it (never "
              "right: these lights flash yellow or red). Resume: the detections in a row that resume a lost target "
              "(`lost.resume_hits`; 2 is `buffer.confirm_hits`, a new light's).", "",
              "| seed | lost memory | resume | dark hold | camera motion | flashing lights | ids per light (mean, max) | "
              "reported flashing after 2 s | reported in lit phases after 2 s | reported in dark phases after 2 s | GREEN frames |",
              "|---|---|---|---|---|---|---|---|---|---|---|"]
    onoff = lambda v: "on" if v else "off"
    for r in blind:
        lines.append(f"| {r['seed']} | {onoff(r['lost'])} | {r['resume_hits']} | {onoff(r['hold'])} | {onoff(r['motion'])} | "
                     f"{r['lights']} | {r['ids_mean']:.2f}, {r['ids_max']} | {100 * r['flashing_share']:.0f} % | "
                     f"{100 * r['lit_share']:.0f} % | {100 * r['dark_share']:.0f} % | {r['green_frames']} |")
    lines += ["", "All three seeds pooled, per setting (the goals: ids per flashing light mean <= 1.1, flashing on >= 90 % "
              "of its frames after its first 2 s, no GREEN):", "",
              "| detector | lost memory | resume | dark hold | camera motion | flashing lights | ids per light (mean) | "
              "reported flashing after 2 s | reported in lit phases after 2 s | GREEN frames |",
              "|---|---|---|---|---|---|---|---|---|---|"]
    for which, group in (("real", real), ("blind in dark phases", blind)):
        for key in dict.fromkeys((r["lost"], r["resume_hits"], r["hold"], r["motion"]) for r in group):
            rs = [r for r in group if (r["lost"], r["resume_hits"], r["hold"], r["motion"]) == key]
            ids = [n for r in rs for n in r["ids"]]
            share = sum(r["flashing_reported"] for r in rs) / max(1, sum(r["flashing_frames"] for r in rs))
            lit = sum(r["lit_reported"] for r in rs) / max(1, sum(r["lit_frames"] for r in rs))
            lines.append(f"| {which} | {onoff(key[0])} | {key[1]} | {onoff(key[2])} | {onoff(key[3])} | {len(ids)} | "
                         f"{sum(ids) / max(1, len(ids)):.2f} | {100 * share:.0f} % | {100 * lit:.0f} % | "
                         f"{sum(r['green_frames'] for r in rs)} |")
    suffix = results_suffix(args)
    (ROOT / "benchmarks" / "results" / f"flashing{suffix}.md").write_text("\n".join(lines) + "\n")
    (ROOT / "benchmarks" / "results" / f"flashing{suffix}.json").write_text(json.dumps({"real_detector": rows, "real_per_light": real,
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


def assign(sample, lights) -> dict[int, int]:
    """Ground-truth track id -> the reported light on it, one to one (Hungarian, on centre
    distance in ground-truth heights): within one height, of a height within a factor of 2."""
    import numpy as np
    from scipy.optimize import linear_sum_assignment

    from tlr.boxes import centre_distance
    if not len(sample.boxes) or not len(lights):
        return {}
    gh = np.maximum(sample.boxes[:, 3] - sample.boxes[:, 1], 2.0)
    rh = np.maximum(lights.xyxy[:, 3] - lights.xyxy[:, 1], 1e-3)
    cost = centre_distance(sample.boxes, lights.xyxy) / gh[:, None]
    ratio = rh[None, :] / gh[:, None]
    cost[(cost > 1.0) | (ratio < 0.5) | (ratio > 2.0)] = 1e6
    rows, cols = linear_sum_assignment(cost)
    return {int(sample.track_ids[i]): int(j) for i, j in zip(rows, cols) if cost[i, j] < 1e6}


def per_light(seed: int, lost: bool, hold: bool, motion: bool = True, detector=None,
              base: PipelineConfig | None = None, resume_hits: int | None = None) -> tuple[dict, list]:
    """Per ground-truth flashing light on drive ``seed``: the row of measures, and the pipeline's
    output. ``detector``: the real one (default: ``LitOnly``, blind in the dark phases); ``base``:
    the config the switches apply to (default: the defaults); ``resume_hits``: ``lost.resume_hits``
    (default: the config's)."""
    import dataclasses
    import hashlib

    import numpy as np

    from tlr.datasets import read_dataset
    from tlr.io.files import read_image

    folder = CACHE / f"flash_{seed}"
    if not (folder / "labels.csv").exists():
        write_synth(SynthConfig(frames=300, seed=seed, flashing_prob=1.0, speed_mps=(4.0, 7.0)), folder)
    samples = read_dataset(folder / "labels.csv")
    det = detector
    if det is None:
        det = LitOnly(samples)
        for k, s in enumerate(samples):
            det.frames[hashlib.sha1(read_image(s.image)[::7, ::7].tobytes()).hexdigest()] = k
    cfg = PipelineConfig() if base is None else base
    resume_hits = cfg.lost.resume_hits if resume_hits is None else resume_hits
    cfg = dataclasses.replace(cfg, lost=dataclasses.replace(cfg.lost, enabled=lost, resume_hits=resume_hits),
                              dark_hold=dataclasses.replace(cfg.dark_hold, enabled=hold),
                              camera_motion=dataclasses.replace(cfg.camera_motion, enabled=motion))
    out = []
    Pipeline(cfg, det).run(FolderSource(folder / "frames"), out.append)
    frames_of: dict[int, list[int]] = {}
    for k, s in enumerate(samples):
        for tid in s.track_ids:
            frames_of.setdefault(int(tid), []).append(k)
    assigned = [assign(s, r.lights) for s, r in zip(samples, out)]
    ids_per, flashing, dark, lit, green = [], [], [], [], 0
    for tid, ks in frames_of.items():
        if len(ks) < 75 or not any(samples[k].flashing[list(samples[k].track_ids).index(tid)] for k in ks):
            continue
        ids, first = set(), None
        for k in ks:
            s, r = samples[k], out[k]
            mine = [int(t) == tid for t in s.track_ids]
            is_dark = LightState(int(s.states[mine][0])) is LightState.OFF
            j = assigned[k].get(tid, -1)
            found = j >= 0
            if first is not None and r.t - first > 2.0:
                (dark if is_dark else lit).append(found)
            if not found:
                continue
            ids.add(int(r.lights.track_id[j]))
            first = r.t if first is None else first
            green += int(LightState(int(r.lights.state[j])) is LightState.GREEN)
            if r.t - first > 2.0:
                flashing.append(bool(r.lights.flashing[j]))
        if ids:
            ids_per.append(len(ids))
    row = {"seed": seed, "lost": lost, "hold": hold, "motion": motion, "resume_hits": resume_hits,
           "dark_share": float(np.mean(dark)) if dark else 0.0, "lit_share": float(np.mean(lit)) if lit else 0.0,
           "lit_frames": len(lit), "lit_reported": int(sum(lit)),
           "lights": len(ids_per), "ids_mean": float(np.mean(ids_per)) if ids_per else 0.0,
           "ids_max": max(ids_per, default=0), "flashing_share": float(np.mean(flashing)) if flashing else 0.0,
           "green_frames": green, "ids": ids_per, "flashing_frames": len(flashing), "flashing_reported": int(sum(flashing))}
    print({k: v for k, v in row.items() if k != "ids"}, flush=True)
    return row, out


if __name__ == "__main__":
    main()
