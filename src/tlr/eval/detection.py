"""Detection metrics: greedy matching at IoU >= 0.5 with don't-care boxes, precision / recall /
F1 at the operating threshold, recall by box height, state accuracy on matched boxes, and
AP50 / COCO AP through pycocotools."""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np

from tlr.boxes import ioa_matrix, iou_matrix
from tlr.types import DETECTOR_CLASSES, LightState

HEIGHT_BUCKETS = (("<16", 0, 16), ("16-32", 16, 32), (">32", 32, 1e9))
IOU_BUCKETS = (("<16", 0, 16), ("16-32", 16, 32), ("32-64", 32, 64), ("64-128", 64, 128), (">128", 128, 1e9))


@dataclass
class ImageMatch:
    tp_pred: np.ndarray      # indices of predictions that matched
    tp_gt: np.ndarray        # their ground-truth indices
    fp: np.ndarray           # prediction indices counted as false positives
    ignored: np.ndarray      # prediction indices on don't-care boxes
    fn_gt: np.ndarray        # unmatched ground-truth indices


def match_image(pred: np.ndarray, scores: np.ndarray, gt: np.ndarray, dontcare: np.ndarray,
                iou_threshold: float = 0.5) -> ImageMatch:
    """Greedy by score: each prediction takes the best still-unmatched ground truth with
    IoU >= threshold; an unmatched prediction lying mostly (IoA >= 0.5) on a don't-care box, or
    with IoU >= threshold to one, is ignored; anything else is a false positive."""
    order = np.argsort(-scores, kind="stable")
    ious = iou_matrix(pred, gt)
    taken = np.zeros(len(gt), bool)
    tp_pred, tp_gt, fp, ignored = [], [], [], []
    dc_ioa = ioa_matrix(pred, dontcare) if len(dontcare) else np.zeros((len(pred), 0))
    dc_iou = iou_matrix(pred, dontcare) if len(dontcare) else np.zeros((len(pred), 0))
    for i in order:
        if len(gt):
            cand = np.where(taken, -1.0, ious[i])
            j = int(cand.argmax())
            if cand[j] >= iou_threshold:
                taken[j] = True
                tp_pred.append(i); tp_gt.append(j)
                continue
        if dc_ioa.shape[1] and (dc_ioa[i].max() >= 0.5 or dc_iou[i].max() >= iou_threshold):
            ignored.append(i)
        else:
            fp.append(i)
    a = lambda x: np.asarray(x, np.int64)
    return ImageMatch(a(tp_pred), a(tp_gt), a(fp), a(ignored), a(np.nonzero(~taken)[0]))


@dataclass
class DetectionCounts:
    tp: int = 0
    fp: int = 0
    fn: int = 0
    state_correct: int = 0
    by_height: dict[str, list[int]] = field(default_factory=lambda: {n: [0, 0] for n, _, _ in HEIGHT_BUCKETS})
    confusion: np.ndarray = field(default_factory=lambda: np.zeros((4, 4), np.int64))  # [true, predicted]

    def add(self, m: ImageMatch, gt_boxes: np.ndarray, gt_states: np.ndarray, pred_states: np.ndarray) -> None:
        self.tp += len(m.tp_pred)
        self.fp += len(m.fp)
        self.fn += len(m.fn_gt)
        heights = gt_boxes[:, 3] - gt_boxes[:, 1]
        matched = np.zeros(len(gt_boxes), bool)
        matched[m.tp_gt] = True
        for name, lo, hi in HEIGHT_BUCKETS:
            sel = (heights >= lo) & (heights < hi)
            self.by_height[name][0] += int((matched & sel).sum())
            self.by_height[name][1] += int(sel.sum())
        for i, j in zip(m.tp_pred, m.tp_gt):
            t = LightState(int(gt_states[j])).detector_class()
            p = int(pred_states[i])
            self.confusion[t, p] += 1
            self.state_correct += int(t == p)

    def summary(self) -> dict:
        p = self.tp / max(1, self.tp + self.fp)
        r = self.tp / max(1, self.tp + self.fn)
        return {
            "tp": self.tp, "fp": self.fp, "fn": self.fn, "precision": p, "recall": r,
            "f1": 2 * p * r / max(1e-12, p + r),
            "state_accuracy": self.state_correct / max(1, self.tp),
            "recall_by_height": {n: (v[0] / v[1] if v[1] else None) for n, v in self.by_height.items()},
            "boxes_by_height": {n: v[1] for n, v in self.by_height.items()},
            "state_confusion": {"classes": list(DETECTOR_CLASSES), "rows_true_cols_predicted": self.confusion.tolist()},
        }


def coco_ap(gts: list[tuple[np.ndarray, np.ndarray]], preds: list[tuple[np.ndarray, np.ndarray]]) -> dict:
    """Class-agnostic AP50 and AP@[.5:.95] with pycocotools. ``gts``: per image (boxes, dontcare);
    ``preds``: per image (boxes, scores). Don't-care boxes are COCO crowd regions."""
    try:
        from pycocotools.coco import COCO
        from pycocotools.cocoeval import COCOeval
    except ImportError as e:
        raise ImportError("AP needs pycocotools: pip install 'tlr[eval]'") from e
    import contextlib
    import io

    images, anns, dets = [], [], []
    for i, ((boxes, dc), (pb, ps)) in enumerate(zip(gts, preds), start=1):
        images.append({"id": i, "width": 1, "height": 1})
        for b, crowd in [(b, 0) for b in boxes] + [(b, 1) for b in dc]:
            x1, y1, x2, y2 = (float(v) for v in b)
            anns.append({"id": len(anns) + 1, "image_id": i, "category_id": 1, "bbox": [x1, y1, x2 - x1, y2 - y1],
                         "area": (x2 - x1) * (y2 - y1), "iscrowd": crowd})
        for b, s in zip(pb, ps):
            x1, y1, x2, y2 = (float(v) for v in b)
            dets.append({"image_id": i, "category_id": 1, "bbox": [x1, y1, x2 - x1, y2 - y1], "score": float(s)})
    if not anns or not dets:
        return {"ap50": 0.0, "ap": 0.0}
    gt = COCO()
    gt.dataset = {"images": images, "annotations": anns, "categories": [{"id": 1, "name": "traffic light"}]}
    with contextlib.redirect_stdout(io.StringIO()):
        gt.createIndex()
        dt = gt.loadRes(dets)
        ev = COCOeval(gt, dt, "bbox")
        ev.params.maxDets = [1, 10, 100]
        ev.params.areaRng = [[0, 1e10]] * 4  # lights are all "small" in COCO's terms; one range
        ev.evaluate(); ev.accumulate(); ev.summarize()
    return {"ap50": float(ev.stats[1]), "ap": float(ev.stats[0])}


def evaluate_detector(predict, samples, *, score_threshold: float, iou_threshold: float = 0.5,
                      progress=None) -> dict:
    """Run ``predict(image) -> Detections`` (called with every box down to a low score) over
    ``samples`` and score it: counts at ``score_threshold``, AP over all scores, images/s."""
    import time

    from tlr.io.files import read_image

    counts = DetectionCounts()
    gts, preds = [], []
    matched_iou: dict[str, list[float]] = {n: [] for n, _, _ in IOU_BUCKETS}
    elapsed = 0.0
    for n, s in enumerate(samples):
        image = read_image(s.image)
        t0 = time.perf_counter()
        dets = predict(image)
        elapsed += time.perf_counter() - t0
        gts.append((s.boxes, s.dontcare))
        preds.append((dets.xyxy, dets.score))
        op = dets[dets.score >= score_threshold]
        m = match_image(op.xyxy, op.score, s.boxes, s.dontcare, iou_threshold)
        counts.add(m, s.boxes, s.states, op.state)
        if len(m.tp_pred):   # box definition: how well matched boxes fit, by the light's height
            ious = iou_matrix(op.xyxy[m.tp_pred], s.boxes[m.tp_gt]).diagonal()
            heights = s.boxes[m.tp_gt, 3] - s.boxes[m.tp_gt, 1]
            for name, lo, hi in IOU_BUCKETS:
                matched_iou[name] += ious[(heights >= lo) & (heights < hi)].tolist()
        if progress:
            progress(n + 1, len(samples))
    result = counts.summary()
    result.update(coco_ap(gts, preds))
    # precision / recall / F1 over thresholds, so the operating point is a visible choice
    sweep, sweep_counts = [], []
    for th in np.round(np.arange(0.1, 0.95, 0.05), 2):
        tp = fp = fn = 0
        for (boxes, dc), (pb, ps) in zip(gts, preds):
            keep = ps >= th
            m = match_image(pb[keep], ps[keep], boxes, dc, iou_threshold)
            tp += len(m.tp_pred); fp += len(m.fp); fn += len(m.fn_gt)
        p_, r_ = tp / max(1, tp + fp), tp / max(1, tp + fn)
        sweep.append({"threshold": float(th), "precision": p_, "recall": r_, "f1": 2 * p_ * r_ / max(1e-12, p_ + r_)})
        sweep_counts.append({"threshold": float(th), "tp": tp, "fp": fp, "fn": fn})
    result["threshold_sweep"] = sweep
    result["threshold_sweep_counts"] = sweep_counts
    result["matched_iou_by_height"] = {k: (float(np.median(v)) if v else None) for k, v in matched_iou.items()}
    result["images"] = len(samples)
    result["fps"] = len(samples) / max(elapsed, 1e-9)
    result["score_threshold"] = score_threshold
    result["iou_threshold"] = iou_threshold
    return result


def format_table(r: dict) -> str:
    lines = [f"images {r['images']}   score >= {r['score_threshold']:.2f}   IoU >= {r['iou_threshold']:.2f}",
             f"TP {r['tp']}  FP {r['fp']}  FN {r['fn']}",
             f"precision {r['precision']:.3f}  recall {r['recall']:.3f}  F1 {r['f1']:.3f}",
             f"AP50 {r['ap50']:.3f}  AP[.5:.95] {r['ap']:.3f}",
             f"state accuracy (matched) {r['state_accuracy']:.3f}",
             "recall by box height: " + "  ".join(
                 f"{k} px {v:.3f} (n={r['boxes_by_height'][k]})" if v is not None else f"{k} px - (n=0)"
                 for k, v in r["recall_by_height"].items()),
             f"images/s {r['fps']:.1f}"]
    return "\n".join(lines)
