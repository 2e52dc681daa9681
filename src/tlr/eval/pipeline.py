"""Whole-system evaluation (the paper's Table 6, Fig. 11, Fig. 12) and the significance test
(method.md section 7).

The pipeline runs over every frame of a folder in name order; the frames the label file lists
are scored (an image row without boxes is a frame with no light; unlisted frames are processed
but not scored; in live mode only frames that were processed can be scored). A reported light
of any state counts as a detection for precision and recall (IoU >= 0.5, don't-care boxes
neither count nor penalise); state accuracy compares states on matched lights, where a
flashing ground-truth light is expected to be reported as its lit colour.
"""

from __future__ import annotations

from pathlib import Path

import numpy as np

from tlr.boxes import iou_matrix

from tlr.datasets.sample import Sample
from tlr.errors import TlrError
from tlr.eval.detection import match_image
from tlr.io.sources import FolderSource
from tlr.types import LightState

STATE_NAMES = ("red", "yellow", "green", "off", "unknown")


def _truth_state(state: int, orig: str, flashing: bool) -> int:
    st = LightState(int(state))
    if flashing and orig.startswith("flashing_"):
        return 1 if orig.endswith("yellow") else 0
    if st is LightState.RED_YELLOW:
        return 0
    return min(int(st), 4)


def _pred_state(state: int) -> int:
    st = LightState(int(state))
    return 0 if st is LightState.RED_YELLOW else min(int(st), 4)


def score_frames(samples_by_name: dict[str, Sample], outputs: dict[str, object]) -> dict:
    """``outputs``: frame file name -> Detections reported on it."""
    tp = fp = fn = correct = 0
    confusion = np.zeros((4, 5), np.int64)
    scored = 0
    for name, s in samples_by_name.items():
        if name not in outputs:
            continue
        lights = outputs[name]
        scored += 1
        m = match_image(lights.xyxy, lights.score, s.boxes, s.dontcare, 0.5)
        tp += len(m.tp_pred); fp += len(m.fp); fn += len(m.fn_gt)
        for i, j in zip(m.tp_pred, m.tp_gt):
            t = _truth_state(s.states[j], s.orig_labels[j], bool(s.flashing[j]))
            p = _pred_state(lights.state[i])
            confusion[min(t, 3), p] += 1
            correct += int(t == p)
    precision = tp / max(1, tp + fp)
    recall = tp / max(1, tp + fn)
    return {"scored_frames": scored, "tp": tp, "fp": fp, "fn": fn, "precision": precision, "recall": recall,
            "f1": 2 * precision * recall / max(1e-12, precision + recall), "state_accuracy": correct / max(1, tp),
            "state_confusion": {"rows_true": list(STATE_NAMES[:4]), "cols_predicted": list(STATE_NAMES),
                                "counts": confusion.tolist()}}


def evaluate_pipeline(samples: list[Sample], frames_dir: Path, config, detector, *, live: bool = False,
                      detector_only: bool = False, source_fps: float | None = None) -> dict:
    from tlr.pipeline.runner import Pipeline

    if not samples:
        raise TlrError("no labelled frames to score")
    source = FolderSource(Path(frames_dir))
    names = [p.name for p in source.paths]
    by_name = {s.image.name: s for s in samples}
    if not set(by_name) & set(names):
        raise TlrError(f"none of the labelled images is a frame in {frames_dir}")
    outputs: dict[str, object] = {}

    def on_result(r):
        outputs[names[r.index]] = r.lights

    pipe = Pipeline(config, detector, live=live, detector_only=detector_only, source_fps=source_fps)
    summary = pipe.run(source, on_result)
    result = score_frames(by_name, outputs)
    result["identity"] = identity_metrics(by_name, outputs)
    result.update({"frames": summary.frames_processed, "frames_read": summary.frames_read,
                   "processing_time_s": summary.wall_s, "fps": summary.fps, **{k: v for k, v in summary.as_dict().items()
                                                                              if k.startswith("thread_")},
                   "mode": summary.mode})
    return result


def identity_metrics(by_name: dict[str, Sample], outputs: dict[str, object], iou: float = 0.5) -> dict | None:
    """IDF1, ID switches, fragmentations and MOTA (py-motmetrics) of the output tracks against the
    ground truth's track ids, on the labelled frames in name order; None where the labels carry no
    track ids (or motmetrics is not installed: the [eval] extra). Don't-care boxes are left out."""
    try:
        import motmetrics as mm
    except ImportError:
        return None
    names = sorted(n for n in by_name if n in outputs)
    if not names or not any((by_name[n].track_ids >= 0).any() for n in names if len(by_name[n].boxes)):
        return None
    acc = mm.MOTAccumulator(auto_id=True)
    for n in names:
        s, out = by_name[n], outputs[n]
        keep = s.track_ids >= 0
        gt, gid = s.boxes[keep], s.track_ids[keep]
        hyp, hid = np.asarray(out.xyxy, np.float32).reshape(-1, 4), np.asarray(out.track_id, np.int64)
        # 1 - IoU, NaN (no match) below the threshold: motmetrics' own iou_matrix needs numpy < 2
        dist = 1.0 - iou_matrix(gt, hyp) if len(gt) and len(hyp) else np.zeros((len(gt), len(hyp)))
        dist = np.where(dist > 1 - iou, np.nan, dist)
        acc.update(list(map(int, gid)), list(map(int, hid)), dist)
    m = mm.metrics.create().compute(acc, metrics=["idf1", "idp", "idr", "num_switches", "num_fragmentations", "mota",
                                                  "num_unique_objects"], name="all")
    row = m.loc["all"]
    return {"idf1": float(row["idf1"]), "idp": float(row["idp"]), "idr": float(row["idr"]),
            "id_switches": int(row["num_switches"]), "fragmentations": int(row["num_fragmentations"]),
            "mota": float(row["mota"]), "lights": int(row["num_unique_objects"])}


def t_test(sample: list[float], mu0: float, alpha: float = 0.05) -> dict:
    """One-sample t-test (paper eq. 15-17): T = (mean - mu0) / S * sqrt(n), reject H0 (mean <= mu0)
    when T > t_{1-alpha}(n-1)."""
    from scipy import stats

    x = np.asarray(sample, np.float64)
    n = len(x)
    if n < 2:
        raise TlrError("the t-test needs at least two sequences")
    s = float(x.std(ddof=1))
    t = (x.mean() - mu0) / s * np.sqrt(n) if s > 0 else (np.inf if x.mean() > mu0 else -np.inf)
    crit = float(stats.t.ppf(1 - alpha, n - 1))
    return {"n": n, "mean": float(x.mean()), "mu0": mu0, "S": s, "T": float(t), "critical": crit,
            "p_value": float(stats.t.sf(t, n - 1)), "reject_h0": bool(t > crit)}


def save_thread_plot(results: dict[str, dict], path: Path) -> None:
    """Per-thread time per item (Fig. 12) for one or more runs, as a bar chart PNG."""
    import matplotlib
    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    from tlr.io.files import atomic_path

    threads = ("reading", "detection", "tracking")
    fig, ax = plt.subplots(figsize=(6, 3.5), dpi=110)
    width = 0.8 / max(1, len(results))
    for k, (name, r) in enumerate(results.items()):
        vals = [r["thread_ms_per_item"][t] for t in threads]
        xs = np.arange(3) + k * width
        ax.bar(xs, vals, width, label=name)
        for x, v in zip(xs, vals):
            ax.text(x, v, f"{v:.1f}", ha="center", va="bottom", fontsize=7)
    ax.set_xticks(np.arange(3) + width * (len(results) - 1) / 2)
    ax.set_xticklabels([f"{t}\n(ms per {'frame' if t != 'detection' else 'detection'})" for t in threads])
    ax.set_ylabel("ms")
    ax.set_title("Time per item, by thread")
    ax.legend(fontsize=8)
    ax.grid(axis="y", alpha=0.3)
    fig.tight_layout()
    with atomic_path(path) as tmp:
        fig.savefig(tmp, format="png")
    plt.close(fig)
