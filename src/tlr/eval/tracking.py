"""The single-target tracking protocol of the paper's section 3.3.

Each run of consecutive labelled frames is a sequence. Each labelled light in it is initialised
from its first ground-truth box and tracked, with no re-detection, to the end of its presence in
the run (lights are followed by track id where the labels carry one, else by chaining each box
to the nearest box of the previous frame). Metrics per light-sequence and overall: mean centre
error (px), mean IoU, success-plot AUC (mean over IoU thresholds 0, 0.05, ..., 1 of the
fraction of frames whose IoU exceeds the threshold), precision at a centre-error threshold, and
the tracker's own frames per second.
"""

from __future__ import annotations

import time
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from tlr.boxes import centre_distance, iou_matrix
from tlr.datasets.sample import Sample
from tlr.errors import TlrError
from tlr.io.files import list_images, read_image

IOU_THRESHOLDS = np.linspace(0, 1, 21)
ERROR_THRESHOLDS = np.arange(0, 51, 1.0)


@dataclass
class LightRun:
    name: str
    frames: list[Path]
    boxes: np.ndarray        # (T, 4) ground truth per frame


def light_runs(samples: list[Sample], frames_dir: Path | None = None, min_length: int = 3,
               min_height: float = 0.0) -> list[LightRun]:
    """Split labelled frames into runs and lights into per-light box sequences."""
    if not samples:
        raise TlrError("no labelled frames")
    folder = Path(frames_dir) if frames_dir else samples[0].image.parent
    frames = list_images(folder)
    if not frames:
        raise TlrError(f"no frames in {folder}")
    by_name = {s.image.name: s for s in samples}
    runs, current = [], []
    for f in frames:
        s = by_name.get(f.name)
        if s is not None and len(s.boxes):
            current.append((f, s))
        else:
            if len(current) >= min_length:
                runs.append(current)
            current = []
    if len(current) >= min_length:
        runs.append(current)
    out: list[LightRun] = []
    for run in runs:
        # chains of boxes across the run: by track id if present, else nearest centre
        active: dict[int, tuple[list[Path], list[np.ndarray], int]] = {}
        finished = []
        next_key = 0
        for t, (f, s) in enumerate(run):
            ids = s.track_ids
            used = set()
            for j, box in enumerate(s.boxes):
                key = None
                if ids[j] >= 0:
                    key = int(ids[j]) if int(ids[j]) in active and active[int(ids[j])][2] == t - 1 else None
                    if key is None:
                        if int(ids[j]) in active:
                            finished.append(active.pop(int(ids[j])))
                        key = int(ids[j])
                        active[key] = ([], [], t - 1)
                else:
                    best, best_d = None, np.inf
                    for k, (_, bs, last) in active.items():
                        if last != t - 1 or k in used:
                            continue
                        d = float(centre_distance(bs[-1][None], box[None])[0, 0])
                        h = float(bs[-1][3] - bs[-1][1])
                        if d < max(2.0 * h, 4.0) and d < best_d:
                            best, best_d = k, d
                    if best is None:
                        best = -(next_key + 1)
                        next_key += 1
                        active[best] = ([], [], t - 1)
                    key = best
                used.add(key)
                fs, bs, _ = active[key]
                fs.append(f); bs.append(box)
                active[key] = (fs, bs, t)
            for k in [k for k, v in active.items() if v[2] != t]:
                finished.append(active.pop(k))
        finished += list(active.values())
        for fs, bs, _ in finished:
            if len(fs) >= min_length and bs[0][3] - bs[0][1] >= min_height:
                out.append(LightRun(f"{fs[0].stem}-{fs[-1].stem}@{int(bs[0][0])},{int(bs[0][1])}", fs, np.asarray(bs)))
    return out


def make_tracker(name: str, frame: np.ndarray, box: np.ndarray, *, channels: tuple[str, ...], seed: int):
    if name == "icft":
        from tlr.tracking.icft import ICFT, ICFTConfig
        return ICFT(frame, box, config=ICFTConfig(channels=channels), rng=np.random.default_rng(seed))
    from tlr.tracking.opencv_trackers import OpenCVTracker
    return OpenCVTracker(name, frame, box)


def track_run(run: LightRun, tracker: str, channels: tuple[str, ...], seed: int, cache: dict | None = None) -> dict:
    def load(p):
        if cache is None:
            return read_image(p)
        if p not in cache:
            cache[p] = read_image(p)
        return cache[p]

    t = make_tracker(tracker, load(run.frames[0]), run.boxes[0], channels=channels, seed=seed)
    preds = [run.boxes[0]]
    elapsed = 0.0
    for f in run.frames[1:]:
        frame = load(f)
        t0 = time.perf_counter()
        box, _ = t.update(frame)
        elapsed += time.perf_counter() - t0
        preds.append(np.asarray(box, np.float32))
    preds = np.asarray(preds)[1:]
    gt = run.boxes[1:]
    iou = np.diag(iou_matrix(preds, gt))
    err = np.diag(centre_distance(preds, gt))
    return {"name": run.name, "frames": len(gt), "iou": iou, "error": err, "time_s": elapsed,
            "height_px": float(np.mean(gt[:, 3] - gt[:, 1]))}


def summarise(results: list[dict], precision_px: float) -> dict:
    if not results:
        raise TlrError("no light sequences to evaluate (need runs of >= min_length labelled frames)")
    iou = np.concatenate([r["iou"] for r in results])
    err = np.concatenate([r["error"] for r in results])
    success = [(iou > th).mean() for th in IOU_THRESHOLDS]
    precision_curve = [(err <= th).mean() for th in ERROR_THRESHOLDS]
    frames = sum(r["frames"] for r in results)
    seconds = sum(r["time_s"] for r in results)
    per_seq = [{"name": r["name"], "frames": r["frames"], "mean_iou": float(r["iou"].mean()),
                "centre_error": float(r["error"].mean()), "height_px": r["height_px"],
                "auc": float(np.mean([(r["iou"] > th).mean() for th in IOU_THRESHOLDS]))} for r in results]
    return {"sequences": len(results), "frames": frames, "mean_iou": float(iou.mean()), "auc": float(np.mean(success)),
            "centre_error": float(err.mean()), "precision": float((err <= precision_px).mean()),
            "precision_px": precision_px, "fps": frames / max(seconds, 1e-9),
            "success_curve": {"thresholds": IOU_THRESHOLDS.tolist(), "success": [float(v) for v in success]},
            "precision_curve": {"thresholds_px": ERROR_THRESHOLDS.tolist(), "precision": [float(v) for v in precision_curve]},
            "per_sequence": per_seq}


def evaluate_tracking(samples: list[Sample], *, tracker: str = "icft", channels: tuple[str, ...] = ("hsv", "lbp"),
                      frames_dir: Path | None = None, precision_px: float = 5.0, seed: int = 0,
                      min_length: int = 3, min_height: float = 0.0) -> dict:
    runs = light_runs(samples, frames_dir, min_length, min_height)
    cache: dict = {}
    results = [track_run(r, tracker, channels, seed + i, cache) for i, r in enumerate(runs)]
    out = summarise(results, precision_px)
    out.update({"tracker": tracker, "channels": "+".join(channels) if tracker == "icft" else None})
    return out


def save_plots(results: dict[str, dict], out_prefix: str | Path) -> list[Path]:
    """Success and precision plots (one curve per tracker) as PNG; needs matplotlib."""
    try:
        import matplotlib
        matplotlib.use("Agg")
        import matplotlib.pyplot as plt
    except ImportError as e:
        raise TlrError("plots need matplotlib: pip install 'tlr[eval]'") from e
    from tlr.io.files import atomic_path

    paths = []
    for kind in ("success", "precision"):
        fig, ax = plt.subplots(figsize=(5, 4), dpi=110)
        for name, r in results.items():
            if kind == "success":
                c = r["success_curve"]
                ax.plot(c["thresholds"], c["success"], label=f"{name} [AUC {r['auc']:.3f}]")
            else:
                c = r["precision_curve"]
                ax.plot(c["thresholds_px"], c["precision"], label=f"{name} [{r['precision']:.3f} @ {r['precision_px']:g}px]")
        ax.set_xlabel("IoU threshold" if kind == "success" else "centre error threshold (px)")
        ax.set_ylabel("fraction of frames")
        ax.set_title("Success plot" if kind == "success" else "Precision plot")
        ax.set_ylim(0, 1.02)
        ax.grid(alpha=0.3)
        ax.legend(fontsize=8)
        fig.tight_layout()
        path = Path(f"{out_prefix}_{kind}.png")
        with atomic_path(path) as tmp:
            fig.savefig(tmp, format="png")
        plt.close(fig)
        paths.append(path)
    return paths
