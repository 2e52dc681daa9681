"""Live-mode scheduling replayed deterministically: the pipeline's own per-frame logic
(``Recognizer``) driven by a fixed schedule instead of threads and a clock, so the cost of each
thing live mode does differently (frames skipped, detections applied late, fewer detections)
can be measured alone and repeated exactly. Accuracy only; FPS is ``pipeline_speed.py``'s job.

    python benchmarks/live_replay.py                              # the default schedules below
    python benchmarks/live_replay.py --skip 2 --lag 2 --gap 4 --set duplicate_iou=0

Schedule: the tracker takes every ``skip``-th frame; on every ``gap``-th processed frame (and not
before the previous result is in) the detector runs on that frame, and its result is applied
``lag`` processed frames later (0: on the same frame, as in every-frame mode). ``--set KEY=VALUE``
overrides a pipeline config field (``roi.enabled=false``, ``roi.confirm_candidates=always``, ...).

Writes benchmarks/results/live_replay.{md,json} (default schedules only).
"""

from __future__ import annotations

import argparse
import json
import sys
from pathlib import Path

import yaml

sys.path.insert(0, str(Path(__file__).parent))
from _machine import describe, pipeline_drive  # noqa: E402

from tlr.classifier.runtime import StateClassifier  # noqa: E402
from tlr.config import from_dict, to_dict  # noqa: E402
from tlr.datasets import read_dataset  # noqa: E402
from tlr.eval.pipeline import score_frames  # noqa: E402
from tlr.io.sources import FolderSource  # noqa: E402
from tlr.pipeline.config import PipelineConfig  # noqa: E402
from tlr.pipeline.recognizer import Recognizer  # noqa: E402
from tlr.pipeline.run import make_detector  # noqa: E402

ROOT = Path(__file__).resolve().parents[1]
SHARED = ROOT.parent / "shared" / "data"
# (name, skip, lag, gap, live): every-frame mode as it runs, then live-like scheduling
SCHEDULES = [("every-frame", 1, 0, 3, False), ("every 2nd frame", 2, 0, 4, True),
             ("every 2nd frame, detections 2 frames late", 2, 2, 4, True)]


def sequences(frames: int):
    out = []
    if (SHARED / "udacity_site").exists():
        out.append(("udacity_site", read_dataset(SHARED / "udacity_site" / "labels.csv"), SHARED / "udacity_site" / "frames"))
    for seed in (21, 22, 23, 24):   # the drives of pipeline_speed.py
        folder = pipeline_drive(seed, frames)
        out.append((f"synthetic seed {seed}", read_dataset(folder / "labels.csv"), folder / "frames"))
    return out


def with_overrides(cfg: PipelineConfig, sets: list[str]) -> PipelineConfig:
    data = to_dict(cfg)
    for item in sets:
        key, sep, value = item.partition("=")
        if not sep:
            raise SystemExit(f"--set needs KEY=VALUE, got {item!r}")
        node = data
        *parents, leaf = key.split(".")
        for p in parents:
            node = node[p]
        node[leaf] = yaml.safe_load(value)
    return from_dict(PipelineConfig, data, "--set")


def replay(samples, frames_dir: Path, cfg: PipelineConfig, det, skip: int, lag: int, gap: int, live: bool) -> dict:
    rec = Recognizer(cfg, roi_detector=det.detect_rois if cfg.roi.enabled else None, live=live,
                     classifier=StateClassifier.from_config(cfg.classifier))
    source = FolderSource(frames_dir)
    names = [p.name for p in source.paths]
    outputs, pending = {}, []
    last_start, busy_until = -(10 ** 9), -1
    ids = set()
    for step, (i, t, frame) in enumerate(f for k, f in enumerate(source) if k % skip == 0):
        rec.track(i, frame)
        for item in [p for p in pending if p[0] <= step]:
            pending.remove(item)
            rec.apply_detection(item[1], item[2], i, frame, item[3])
        if step - last_start >= gap and step >= busy_until:
            d = det(frame)
            if lag == 0:
                rec.apply_detection(i, d, i, frame)
            else:
                pending.append((step + lag, i, d, frame))
            last_start, busy_until = step, step + lag
        rec.refine(i, frame)
        outputs[names[i]] = out = rec.output(i, t, frame)
        ids.update(int(x) for x in out.track_id)
    by_name = {s.image.name: s for s in samples if s.image.name in outputs}
    r = score_frames(by_name, outputs)
    r["track_ids"] = len(ids)
    return r


def main():
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--skip", type=int)
    ap.add_argument("--lag", type=int)
    ap.add_argument("--gap", type=int)
    ap.add_argument("--live", action="store_true", help="the Recognizer's live-mode behaviour (custom schedule)")
    ap.add_argument("--set", action="append", default=[], metavar="KEY=VALUE")
    ap.add_argument("--synth-frames", type=int, default=300)
    args = ap.parse_args()
    custom = args.skip is not None or args.lag is not None or args.gap is not None
    schedules = [("custom", args.skip or 1, args.lag or 0, args.gap or 3, args.live)] if custom else SCHEDULES
    cfg = with_overrides(PipelineConfig(), args.set)
    det = make_detector(cfg)
    rows = []
    for name, samples, frames in sequences(args.synth_frames):
        for label, skip, lag, gap, live in schedules:
            r = replay(samples, frames, cfg, det, skip, lag, gap, live)
            rows.append({"sequence": name, "schedule": label, "skip": skip, "lag": lag, "gap": gap, "live": live,
                         **{k: r[k] for k in ("precision", "recall", "f1", "state_accuracy", "track_ids")}})
            print(f"{name:20s} {label:42s} P {r['precision']:.3f} R {r['recall']:.3f} F1 {r['f1']:.3f} "
                  f"state {r['state_accuracy']:.3f} ids {r['track_ids']}", flush=True)
    if custom or args.set:
        return
    lines = ["# Live-mode scheduling, replayed deterministically", "", f"Machine: {describe()}",
             "Command: `python benchmarks/live_replay.py`", "",
             "The pipeline's per-frame logic on a fixed schedule (no threads, no clock): the cost of each thing "
             "live mode does differently, alone. Shipped model and default pipeline config.", "",
             "| sequence | schedule | precision | recall | F1 | state accuracy | track ids |", "|---|---|---|---|---|---|---|"]
    for r in rows:
        lines.append(f"| {r['sequence']} | {r['schedule']} | {r['precision']:.3f} | {r['recall']:.3f} | {r['f1']:.3f} | "
                     f"{r['state_accuracy']:.3f} | {r['track_ids']} |")
    out = ROOT / "benchmarks" / "results"
    (out / "live_replay.md").write_text("\n".join(lines) + "\n")
    (out / "live_replay.json").write_text(json.dumps(rows, indent=1))
    print(f"wrote {out / 'live_replay.md'}")


if __name__ == "__main__":
    main()
