"""``tlr batch``: many recordings, each through the normal ``tlr run`` code path, into one folder
with one summary; on a Ray cluster when one is wanted (``ray`` is the engine: tlr keeps no
scheduler of its own), else one after the other in this process.

* **Inputs**: files (videos, ``.bag``, ``.mcap``), folders (a folder of frames or a ROS 2 bag is
  one recording; any other folder stands for the recordings directly inside it), glob patterns,
  and ``.txt`` files listing any of those, one per line (relative to the list's folder). Every
  input is checked before anything runs; one that does not exist is an error.
* **Outputs**: ``OUT/<name>/`` holds a recording's usual outputs (``<name>`` is its file or
  folder name, made unique); they are written in ``OUT/.partial/<name>`` and moved into place
  when the recording is complete, so a killed batch leaves no half-written results. A
  recording whose ``OUT/<name>/summary.json`` exists is complete and skipped on a re-run.
  ``OUT/summary.json`` (schema ``tlr-batch-1``) and ``OUT/summary.csv`` list every recording:
  input, status (``done``, ``skipped``, ``failed``), the one-line error, frames, duration,
  FPS, tracks, light-frames by state, flashing tracks; and the totals.
* **Ray** (``ray_address``): ``"auto"`` starts a local Ray (no dashboard, no usage statistics
  sent), an address joins a cluster (``ray start --head`` on one machine, ``ray start --address
  HEAD:6379`` on the others). One task per recording with ``num_cpus`` each, its detector and
  tracker on one thread; the models are loaded once per worker process (``_models``) and reused
  by every task it runs; a worker that dies is retried (``max_retries``); a recording that fails
  (a corrupt file) is a ``failed`` row, not a failed batch.
* **Scene mining** (``find``): ``events.csv`` lists every event in the recordings' lights:
  ``flashing`` (a track reported flashing, from its first to its last flashing frame),
  ``state-change`` (a track's state changing between two lit states), ``red-approach`` (a red
  track whose box grew by half or more while red: the car nears a red light). Each event gets a
  contact sheet of four annotated frames (``OUT/events/``) when the recording's video was written.
"""

from __future__ import annotations

import csv
import glob
import json
import logging
import os
import shutil
import time
from collections import Counter
from dataclasses import dataclass, field
from pathlib import Path
from typing import Callable

from tlr.errors import TlrError

log = logging.getLogger(__name__)
BATCH_SCHEMA = "tlr-batch-1"
EVENT_KINDS = ("flashing", "state-change", "red-approach")
LIT = ("red", "yellow", "green", "red_yellow")


@dataclass
class BatchOptions:
    """What every recording of a batch is run with (picklable: it travels to Ray workers)."""

    config: dict = field(default_factory=dict)       # PipelineConfig fields (tlr.config.to_dict)
    live: bool = False
    video: bool = True
    mcap: bool | None = None
    topic: str | None = None
    find: tuple[str, ...] = ()
    shard_s: float = 0.0          # recordings longer than this are split into shards of this length (0: never)
    overlap_s: float = 5.0        # ... each overlapping the next by this much, where tracks are stitched


# -- inputs ---------------------------------------------------------------------------------
def _is_recording(path: Path) -> bool:
    from tlr.io.files import IMAGE_SUFFIXES
    from tlr.io.recording import is_recording
    from tlr.io.sources import VIDEO_SUFFIXES

    if path.is_dir():
        return is_recording(path) or any(p.suffix.lower() in IMAGE_SUFFIXES for p in path.iterdir() if p.is_file())
    return path.suffix.lower() in VIDEO_SUFFIXES or is_recording(path)


def expand_inputs(specs: list[str]) -> list[Path]:
    """The recordings the inputs name, in order, each once (see the module docstring)."""
    out: list[Path] = []

    def add(spec: str, base: Path | None = None) -> None:
        if any(ch in spec for ch in "*?["):
            hits = sorted(glob.glob(str(base / spec) if base and not os.path.isabs(spec) else spec))
            if not hits:
                raise TlrError(f"no file matches {spec}")
            for h in hits:
                add(h)
            return
        path = Path(spec) if base is None or os.path.isabs(spec) else base / spec
        if not path.exists():
            raise TlrError(f"input not found: {path}")
        if path.is_file() and path.suffix.lower() == ".txt":
            for line in path.read_text(encoding="utf-8").splitlines():
                if line.strip() and not line.lstrip().startswith("#"):
                    add(line.strip(), path.parent)
            return
        if _is_recording(path):
            out.append(path)
            return
        if path.is_dir():
            inside = [p for p in sorted(path.iterdir()) if not p.name.startswith(".") and _is_recording(p)]
            if not inside:
                raise TlrError(f"{path}: no recordings in it (videos, .bag, .mcap, ROS 2 bags, folders of frames)")
            out.extend(inside)
            return
        raise TlrError(f"{path}: not a recording (a video, .bag, .mcap, a ROS 2 bag or a folder of frames)")

    for spec in specs:
        add(spec)
    seen, unique = set(), []
    for p in out:
        key = p.resolve()
        if key not in seen:
            seen.add(key)
            unique.append(p)
    return unique


def output_names(inputs: list[Path]) -> list[str]:
    """A folder name per input: its file or folder name, suffixed ``_2``, ``_3`` where taken."""
    from tlr.io.recording import RECORDING_SUFFIXES
    from tlr.io.sources import VIDEO_SUFFIXES

    names, taken = [], Counter()
    for p in inputs:
        base = p.stem if p.is_file() or p.suffix.lower() in VIDEO_SUFFIXES + RECORDING_SUFFIXES else p.name
        taken[base] += 1
        names.append(base if taken[base] == 1 else f"{base}_{taken[base]}")
    return names


# -- one recording ----------------------------------------------------------------------------
_MODELS: dict = {}


def _models(cfg):
    """The detector and the state classifier (None when disabled) for ``cfg``, loaded once per
    process: a Ray worker reuses them for every recording it is given."""
    from tlr.pipeline.run import make_detector

    key = (cfg.detector.model, cfg.detector.backend, cfg.detector.threads, cfg.detector.score_threshold,
           tuple(cfg.detector.pyramid or ()), cfg.classifier.enabled, cfg.classifier.model)
    if key not in _MODELS:
        classifier = None
        if cfg.classifier.enabled:
            from tlr.classifier.runtime import StateClassifier
            classifier = StateClassifier.from_config(cfg.classifier)
        _MODELS[key] = (make_detector(cfg), classifier)
    return _MODELS[key]


def _row(source: str, name: str, status: str, error: str | None = None, summary: dict | None = None) -> dict:
    s = summary or {}
    frames = s.get("frames_processed")
    fps_src = s.get("source_fps") or 0
    return {"input": source, "name": name, "status": status, "error": error, "frames": frames,
            "duration_s": round(s.get("frames_read", 0) / fps_src, 3) if frames is not None and fps_src else None,
            "fps": s.get("fps"), "tracks": s.get("tracks"), "flashing_tracks": s.get("flashing_tracks"),
            "light_frames_by_state": s.get("light_frames_by_state", {}) if summary else {}}


def process_one(source: str, out_root: str, name: str, options: BatchOptions,
                shard: tuple[int, int, int] | None = None, on_frame: Callable[[], None] | None = None) -> dict:
    """Run one recording into ``out_root/name`` (staged in ``out_root/.partial/name``); skipped
    when complete already; a failure is returned as a ``failed`` row with its one-line error.
    ``shard`` (k, first frame, end frame): only those frames, into
    ``.partial/name.shards/k``, left there for ``merge_shards`` (no video, no MCAP)."""
    from tlr.config import from_dict
    from tlr.pipeline.config import PipelineConfig
    from tlr.pipeline.run import run_pipeline

    final = Path(out_root) / name
    if shard is None and (final / "summary.json").is_file():
        try:
            return _row(source, name, "skipped", summary=json.loads((final / "summary.json").read_text(encoding="utf-8")))
        except (OSError, ValueError):
            pass   # unreadable: run it again
    partial = Path(out_root) / ".partial" / (name if shard is None else f"{name}.shards/{shard[0]}")
    shutil.rmtree(partial, ignore_errors=True)
    try:
        cfg = from_dict(PipelineConfig, options.config, "config") if options.config else PipelineConfig()
        detector, classifier = _models(cfg)
        summary = run_pipeline(source, partial, cfg, live=options.live, video=options.video and shard is None,
                               detector=detector, classifier=classifier, topic=options.topic,
                               mcap=options.mcap if shard is None else False,
                               frames=None if shard is None else (shard[1], shard[2]),
                               progress=None if on_frame is None else (lambda done, total: on_frame()))
    except TlrError as e:
        shutil.rmtree(partial, ignore_errors=True)
        return _row(source, name, "failed", str(e).splitlines()[0])
    except Exception as e:   # a decoder or library error: this recording fails, the batch goes on
        shutil.rmtree(partial, ignore_errors=True)
        return _row(source, name, "failed", f"{type(e).__name__}: {str(e).splitlines()[0] if str(e) else ''}".rstrip(": "))
    if shard is not None:
        return {**_row(source, name, "done", summary=summary), "shard": list(shard), "folder": str(partial)}
    return _finish(source, name, final, partial, summary, options)


def _finish(source: str, name: str, final: Path, partial: Path, summary: dict, options: BatchOptions) -> dict:
    if final.exists():
        shutil.rmtree(final)
    os.replace(partial, final)
    row = _row(source, name, "done", summary=summary)
    if options.find:
        row["events"] = find_events(final, options.find)
    return row


# -- long recordings: shards and stitching ------------------------------------------------------
STITCH_DISTANCE = 1.0   # box heights between centres: the same light (the inter-frame buffer's rule)


def shard_ranges(frame_count: int, fps: float, shard_s: float, overlap_s: float) -> list[tuple[int, int]]:
    """Frame ranges [start, end) of ``shard_s`` seconds, each running ``overlap_s`` into the next;
    one range for a recording no longer than a shard and its overlap."""
    size, over = max(1, round(shard_s * fps)), max(1, round(overlap_s * fps))
    if shard_s <= 0 or frame_count <= size + over:
        return [(0, frame_count)]
    return [(a, min(frame_count, a + size + over)) for a in range(0, frame_count - over, size)]


def _near(a, b) -> bool:
    """Centres within ``STITCH_DISTANCE`` heights (of the taller box) and heights within 1.5x."""
    ha, hb = a[3] - a[1], b[3] - b[1]
    if min(ha, hb) <= 0 or max(ha, hb) > 1.5 * min(ha, hb):
        return False
    d = ((a[0] + a[2] - b[0] - b[2]) ** 2 + (a[1] + a[3] - b[1] - b[3]) ** 2) ** 0.5 / 2
    return d <= STITCH_DISTANCE * max(ha, hb)


def stitch(shards: list[tuple[int, list[dict]]]) -> tuple[list[dict], int]:
    """Merge the shards' ``lights.jsonl`` records (each shard: its first frame in the recording,
    its records with frames counted from it) into one sequence with one id per light, and say how
    many tracks were joined across a boundary.

    The rule: in the frames two consecutive shards share, a later shard's track takes the id of
    the earlier shard's track whose box is on the same light (centres within one box height,
    heights within 1.5 times: the inter-frame buffer's test) on the most shared frames, if that
    is at least half of the shared frames on which both are seen (and two frames); each id is
    taken once, the best matches first. Every other track gets a new id. Frames before the
    middle of the shared range come from the earlier shard, the rest from the later."""
    merged: dict[int, dict] = {}
    next_id, joined = 0, 0
    prev: dict[int, dict[int, list]] | None = None   # the previous shard: global id -> {frame: box}
    prev_end = 0
    for first, records in shards:
        local: dict[int, dict[int, list]] = {}
        for rec in records:
            for lt in rec["lights"]:
                local.setdefault(lt["id"], {})[first + rec["frame"]] = lt["box"]
        mapping: dict[int, int] = {}
        if prev is not None:
            shared = range(first, prev_end)
            scores = []
            for g, gb in prev.items():
                for lid, lb in local.items():
                    both = [f for f in shared if f in gb and f in lb]
                    hits = sum(_near(gb[f], lb[f]) for f in both)
                    if hits >= max(2, 0.5 * len(both)):
                        scores.append((hits, g, lid))
            for hits, g, lid in sorted(scores, reverse=True):
                if g not in mapping.values() and lid not in mapping:
                    mapping[lid] = g
                    joined += 1
        for lid in sorted(local):
            if lid not in mapping:
                mapping[lid] = next_id
                next_id += 1
            next_id = max(next_id, mapping[lid] + 1)
        cut = first + (prev_end - first) // 2 if prev is not None else first
        for rec in records:
            f = first + rec["frame"]
            if f < cut:
                continue
            merged[f] = {**rec, "frame": f, "lights": [{**lt, "id": mapping[lt["id"]]} for lt in rec["lights"]]}
        prev = {mapping[lid]: boxes for lid, boxes in local.items()}
        prev_end = first + (max(r["frame"] for r in records) + 1 if records else 0)
    return [merged[f] for f in sorted(merged)], joined


def merge_shards(source: str, out_root: str, name: str, rows: list[dict], options: BatchOptions) -> dict:
    """The shards of one recording into ``out_root/name``: stitched ``lights.jsonl``, its MOT file
    and a summary that adds the shards up (every shard's row must be done)."""
    from tlr.pipeline.outputs import mot_lines

    bad = [r for r in rows if r["status"] != "done"]
    partial_root = Path(out_root) / ".partial"
    if bad:
        shutil.rmtree(partial_root / f"{name}.shards", ignore_errors=True)
        return _row(source, name, "failed", bad[0]["error"])
    rows = sorted(rows, key=lambda r: r["shard"][0])
    shards = []
    summaries = []
    for r in rows:
        folder = Path(r["folder"])
        with open(folder / "lights.jsonl", encoding="utf-8") as f:
            shards.append((r["shard"][1], [json.loads(line) for line in f]))
        summaries.append(json.loads((folder / "summary.json").read_text(encoding="utf-8")))
    records, joined = stitch(shards)
    partial = partial_root / name
    shutil.rmtree(partial, ignore_errors=True)
    partial.mkdir(parents=True)
    with open(partial / "lights.jsonl", "w", encoding="utf-8") as f:
        for rec in records:
            f.write(json.dumps(rec) + "\n")
    with open(partial / "tracks.mot.txt", "w", encoding="utf-8") as f:
        for rec in records:
            f.write("".join(mot_lines(rec)))
    states: Counter = Counter(lt["state"] for rec in records for lt in rec["lights"])
    ids = {lt["id"] for rec in records for lt in rec["lights"]}
    flashing = {lt["id"] for rec in records for lt in rec["lights"] if lt["flashing"]}
    wall = sum(s["wall_s"] for s in summaries)
    summary = {**summaries[0], "frames_read": len(records), "frames_processed": len(records),
               "frames_dropped": 0, "wall_s": round(wall, 3), "fps": round(len(records) / max(wall, 1e-9), 2),
               "truncated": any(s["truncated"] for s in summaries), "tracks": len(ids), "flashing_tracks": len(flashing),
               "light_frames_by_state": dict(states), "video_codec": None,
               "files": [str(Path(out_root) / name / n) for n in ("lights.jsonl", "tracks.mot.txt", "summary.json")],
               "shards": [{"frames": [r["shard"][1], r["shard"][2]], "wall_s": s["wall_s"]} for r, s in zip(rows, summaries)],
               "stitched_tracks": joined}
    (partial / "summary.json").write_text(json.dumps(summary, indent=2), encoding="utf-8")
    shutil.rmtree(partial_root / f"{name}.shards", ignore_errors=True)
    return _finish(source, name, Path(out_root) / name, partial, summary, options)


# -- scene mining -----------------------------------------------------------------------------
def find_events(folder: Path, kinds: tuple[str, ...]) -> list[dict]:
    """The events of ``kinds`` in ``folder/lights.jsonl`` (see the module docstring), each with
    start and end seconds, track id and the states it showed."""
    tracks: dict[int, list[tuple[float, int, str, bool, float]]] = {}
    with open(folder / "lights.jsonl", encoding="utf-8") as f:
        for line in f:
            rec = json.loads(line)
            for lt in rec["lights"]:
                h = lt["box"][3] - lt["box"][1]
                tracks.setdefault(lt["id"], []).append((rec["timestamp"], rec["frame"], lt["state"], lt["flashing"], h))
    events = []
    for tid, obs in sorted(tracks.items()):
        if "flashing" in kinds:
            fl = [o for o in obs if o[3]]
            if fl:
                events.append({"kind": "flashing", "track_id": tid, "start_s": fl[0][0], "end_s": fl[-1][0],
                               "start_frame": fl[0][1], "end_frame": fl[-1][1],
                               "states": "/".join(sorted({o[2] for o in fl}))})
        if "state-change" in kinds:
            lit = [o for o in obs if o[2] in LIT and not o[3]]
            for a, b in zip(lit, lit[1:]):
                if a[2] != b[2]:
                    events.append({"kind": "state-change", "track_id": tid, "start_s": a[0], "end_s": b[0],
                                   "start_frame": a[1], "end_frame": b[1], "states": f"{a[2]}>{b[2]}"})
        if "red-approach" in kinds:
            run: list = []
            for o in obs + [(None, None, "", False, 0.0)]:
                if o[2] == "red":
                    run.append(o)
                    continue
                if len(run) >= 2 and run[-1][4] >= 1.5 * max(run[0][4], 1e-6):
                    events.append({"kind": "red-approach", "track_id": tid, "start_s": run[0][0], "end_s": run[-1][0],
                                   "start_frame": run[0][1], "end_frame": run[-1][1], "states": "red"})
                run = []
    return events


def contact_sheet(video: Path, event: dict, out: Path, n: int = 4) -> Path | None:
    """``n`` annotated frames across ``event`` from ``video``, side by side, as a JPEG."""
    import cv2
    import numpy as np

    cap = cv2.VideoCapture(str(video))
    if not cap.isOpened():
        return None
    a, b = event["start_frame"], max(event["end_frame"], event["start_frame"])
    tiles = []
    for k in np.linspace(a, b, n).round().astype(int):
        cap.set(cv2.CAP_PROP_POS_FRAMES, int(k))
        ok, frame = cap.read()
        if ok:
            tiles.append(cv2.resize(frame, (480, int(480 * frame.shape[0] / frame.shape[1]))))
    cap.release()
    if not tiles:
        return None
    out.parent.mkdir(parents=True, exist_ok=True)
    cv2.imwrite(str(out), np.hstack(tiles), [cv2.IMWRITE_JPEG_QUALITY, 85])
    return out


# -- the batch --------------------------------------------------------------------------------
def _ray_runner(address: str, num_cpus: float, max_retries: int, dashboard: bool):
    os.environ.setdefault("RAY_USAGE_STATS_ENABLED", "0")   # nothing phones home
    try:
        import ray
    except ImportError:
        raise TlrError("--ray needs Ray: pip install 'tlr[fleet]' (or pip install ray)") from None
    if not ray.is_initialized():
        try:
            if address == "auto":   # a local Ray of this machine's cores
                ray.init(include_dashboard=dashboard, log_to_driver=False, configure_logging=False)
            else:
                ray.init(address=address, log_to_driver=False, configure_logging=False)
        except Exception as e:
            raise TlrError(f"cannot start or join Ray at {address} ({str(e).splitlines()[0] if str(e) else type(e).__name__})") from None
    task = ray.remote(num_cpus=num_cpus, max_retries=max_retries)(process_one)

    def run(jobs, done: Callable[[dict], None]) -> None:
        pending = {task.remote(*job): job for job in jobs}
        while pending:
            ready, _ = ray.wait(list(pending), num_returns=1)
            ref = ready[0]
            job = pending.pop(ref)
            try:
                done(ray.get(ref))
            except Exception as e:   # the task's worker died more than max_retries times
                row = _row(job[0], job[2], "failed", f"worker failed: {type(e).__name__}")
                done({**row, "shard": list(job[4])} if len(job) > 4 else row)

    return run


def run_batch(specs: list[str], out: str | Path, options: BatchOptions = BatchOptions(), *, ray_address: str | None = None,
              num_cpus: float = 1.0, max_retries: int = 3, dashboard: bool = False,
              progress: Callable[[int, int, int], None] | None = None) -> dict:
    """Every recording of ``specs`` into ``out``; returns the batch summary (also written as
    ``summary.json`` and ``summary.csv``). ``ray_address``: None runs in this process.
    ``progress(recordings_done, recordings, frames_done)`` is called as frames are processed (in
    this process) or as recordings and shards finish (on Ray)."""
    inputs = expand_inputs(specs)
    for kind in options.find:
        if kind not in EVENT_KINDS:
            raise TlrError(f"--find: unknown event {kind!r}; expected {', '.join(EVENT_KINDS)}")
    out = Path(out)
    if out.exists() and not out.is_dir():
        raise TlrError(f"output {out} exists and is not a folder")
    out.mkdir(parents=True, exist_ok=True)
    names = output_names(inputs)
    if options.shard_s > 0 and options.live:
        raise TlrError("shards are for every-frame runs: --shard-minutes cannot be used with --live")
    jobs, shards_of = [], {}
    for p, n in zip(inputs, names):
        ranges = [(0, 0)]
        if options.shard_s > 0 and not (out / n / "summary.json").is_file():
            ranges = _plan_shards(str(p), options)
        if len(ranges) > 1:
            shards_of[n] = len(ranges)
            jobs += [(str(p), str(out), n, options, (k, a, b)) for k, (a, b) in enumerate(ranges)]
        else:
            jobs.append((str(p), str(out), n, options))
    rows: dict[str, dict] = {}
    pieces: dict[str, list[dict]] = {}
    t0 = time.perf_counter()
    count = {"frames": 0}

    def frame() -> None:   # in this process: each processed frame
        count["frames"] += 1
        if progress:
            progress(len(rows), len(names), count["frames"])

    def done(row: dict) -> None:
        if ray_address and row["status"] == "done":   # on Ray: a task's frames when it ends
            count["frames"] += row["frames"] or 0
        name = row["name"]
        if name in shards_of:   # a shard: the recording is done when its last shard is
            pieces.setdefault(name, []).append(row)
            if len(pieces[name]) < shards_of[name]:
                return
            row = merge_shards(row["input"], str(out), name, pieces.pop(name), options)
        rows[name] = row
        if progress:
            progress(len(rows), len(names), count["frames"])

    if ray_address:
        _ray_runner(ray_address, num_cpus, max_retries, dashboard)(jobs, done)
    else:
        for job in jobs:
            done(process_one(*job, on_frame=frame))
    shutil.rmtree(out / ".partial", ignore_errors=True)
    ordered = [rows[n] for n in names]
    summary = _summarise(ordered, time.perf_counter() - t0, "ray" if ray_address else "in-process")
    if options.find:
        summary["events"] = _write_events(out, ordered)
    _write_summary(out, summary)
    return summary


def _plan_shards(source: str, options: BatchOptions) -> list[tuple[int, int]]:
    """The frame ranges of ``source``'s shards (one range when it cannot be told or is short)."""
    from tlr.io.sources import open_source

    try:
        src = open_source(source, topic=options.topic)
    except TlrError:
        return [(0, 0)]   # it fails when it runs, with its own error
    try:
        n, fps = src.frame_count, src.fps
    finally:
        src.close()
    return [(0, 0)] if not n else shard_ranges(n, fps, options.shard_s, options.overlap_s)


def _summarise(rows: list[dict], wall_s: float, engine: str) -> dict:
    states: Counter = Counter()
    for r in rows:
        states.update(r["light_frames_by_state"])
    ok = [r for r in rows if r["status"] != "failed"]
    return {"schema": BATCH_SCHEMA, "engine": engine, "wall_s": round(wall_s, 2), "recordings": rows,
            "totals": {"recordings": len(rows), "done": sum(r["status"] == "done" for r in rows),
                       "skipped": sum(r["status"] == "skipped" for r in rows),
                       "failed": sum(r["status"] == "failed" for r in rows),
                       "frames": sum(r["frames"] or 0 for r in ok), "duration_s": round(sum(r["duration_s"] or 0 for r in ok), 3),
                       "tracks": sum(r["tracks"] or 0 for r in ok), "flashing_tracks": sum(r["flashing_tracks"] or 0 for r in ok),
                       "light_frames_by_state": dict(states)}}


def _write_events(out: Path, rows: list[dict]) -> int:
    events = [(r, e) for r in rows for e in r.get("events", [])]
    with open(out / "events.csv", "w", newline="", encoding="utf-8") as f:
        w = csv.writer(f)
        w.writerow(["recording", "kind", "track_id", "start_s", "end_s", "states", "contact_sheet"])
        for k, (r, e) in enumerate(events):
            sheet = contact_sheet(out / r["name"] / "annotated.mp4", e, out / "events" / f"{r['name']}_{e['kind']}_{e['track_id']}_{k}.jpg")
            w.writerow([r["input"], e["kind"], e["track_id"], e["start_s"], e["end_s"], e["states"],
                        "" if sheet is None else str(sheet.relative_to(out))])
    return len(events)


def _write_summary(out: Path, summary: dict) -> None:
    from tlr.io.files import write_text

    write_text(out / "summary.json", json.dumps(summary, indent=2))
    cols = ["input", "name", "status", "error", "frames", "duration_s", "fps", "tracks", "flashing_tracks"]
    states = sorted({s for r in summary["recordings"] for s in r["light_frames_by_state"]})
    tmp = out / ".summary.csv.tmp"
    with open(tmp, "w", newline="", encoding="utf-8") as f:
        w = csv.writer(f)
        w.writerow(cols + [f"light_frames_{s}" for s in states])
        for r in summary["recordings"]:
            w.writerow([r[c] if r[c] is not None else "" for c in cols] + [r["light_frames_by_state"].get(s, 0) for s in states])
    os.replace(tmp, out / "summary.csv")
