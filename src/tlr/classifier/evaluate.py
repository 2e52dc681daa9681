"""Accuracy of a state classifier on labelled boxes (no torch): what the model card reports and
``tlr eval classifier`` prints."""

from __future__ import annotations

from pathlib import Path

import cv2
import numpy as np

from tlr.errors import TlrError
from tlr.io.files import read_image
from tlr.types import DETECTOR_CLASSES, LightState

CROP_CLASSES = {"red": 0, "yellow": 1, "green": 2, "off": 3}
IMAGE_SUFFIXES = (".jpg", ".jpeg", ".png", ".bmp")

HEIGHT_BINS = ((0, 10), (10, 20), (20, 10 ** 6))   # the light's longer side, frame pixels


def _bin_name(lo: int, hi: int) -> str:
    return f"{lo}-{hi if hi < 10 ** 6 else ''}px"


def state_class(state, red_yellow: bool = False) -> int:
    """A labelled state's class id: red, yellow, green, off (0-3), red+yellow 4 for a model with
    that class (else red), -1 for UNKNOWN."""
    st = LightState(int(state))
    return 4 if red_yellow and st is LightState.RED_YELLOW else st.detector_class()


def labelled_lights(sample, min_height: float = 3.0, red_yellow: bool = False
                    ) -> tuple[list[int], list[int], list[float]]:
    """The boxes of ``sample`` a classifier learns from and is scored on: (indices, classes,
    longer sides); don't-care boxes and boxes shorter than ``min_height`` px left out."""
    idx, cls, size = [], [], []
    for j, (box, state) in enumerate(zip(sample.boxes, sample.states)):
        c, long_side = state_class(state, red_yellow), float(max(box[2] - box[0], box[3] - box[1]))
        if c >= 0 and long_side >= min_height:
            idx.append(j); cls.append(c); size.append(long_side)
    return idx, cls, size


def crop_folder(folder: str | Path) -> list[tuple[Path, int]]:
    """(image, class) of every single-light crop in ``folder``'s ``red/ yellow/ green/ [off/]``."""
    folder = Path(folder)
    if not folder.is_dir():
        raise TlrError(f"crop folder not found: {folder}")
    items = [(p, cls) for name, cls in CROP_CLASSES.items() if (folder / name).is_dir()
             for p in sorted((folder / name).iterdir()) if p.suffix.lower() in IMAGE_SUFFIXES]
    if not items:
        raise TlrError(f"{folder}: no crops in red/ yellow/ green/ or off/")
    return items


def as_frame(crop: np.ndarray, context: float) -> tuple[np.ndarray, np.ndarray]:
    """A crop whose whole image is the light, as a frame with room for the classifier's context
    (its own border repeated, as in training) and the light's box in it."""
    h, w = crop.shape[:2]
    pad = int(np.ceil(max(h, w) * max(context - 1, 0) / 2)) + 1
    frame = cv2.copyMakeBorder(crop, pad, pad, pad, pad, cv2.BORDER_REPLICATE)
    return frame, np.array([[pad, pad, pad + w, pad + h]], np.float32)


def _result(y: list, pred: list, size: list, names=DETECTOR_CLASSES) -> dict:
    y, pred, size = np.asarray(y, np.int64), np.asarray(pred, np.int64), np.asarray(size)
    conf = np.zeros((len(names), len(names)), np.int64)
    np.add.at(conf, (y, pred), 1)
    by_size = {}
    for lo, hi in HEIGHT_BINS:
        k = (size >= lo) & (size < hi)
        by_size[_bin_name(lo, hi)] = {"n": int(k.sum()), "accuracy": float(np.mean(y[k] == pred[k])) if k.any() else None}
    return {"n": int(len(y)), "accuracy": float(np.mean(y == pred)) if len(y) else None, "by_size": by_size,
            "confusion": conf.tolist(), "classes": list(names)}


CLASS_STATES = (LightState.RED, LightState.YELLOW, LightState.GREEN, LightState.OFF, LightState.RED_YELLOW)


def _keep_errors(errors, classifier, frame, boxes, y, pred, names=DETECTOR_CLASSES) -> None:
    """The classifier's own input crops of the misread boxes, with "true>predicted" captions."""
    if errors is None:
        return
    wrong = [k for k, (t, p) in enumerate(zip(y, pred)) if t != p]
    if wrong:
        crops = classifier.crops(frame, np.asarray(boxes)[wrong])
        for k, c in zip(wrong, crops):
            errors.append((c, f"{names[y[k]]}>{names[pred[k]]}", CLASS_STATES[int(pred[k])]))


def evaluate_crops(classifier, folder: str | Path, progress=None, errors: list | None = None) -> dict:
    """As ``evaluate``, on a folder of single-light crops (``crop_folder``)."""
    items = crop_folder(folder)
    y, pred, size = [], [], []
    for i, (path, cls) in enumerate(items):
        crop = read_image(path)
        frame, box = as_frame(crop, classifier.context)
        y.append(cls)
        pred.append(int(classifier(frame, box)[0].argmax()))
        size.append(float(max(crop.shape[:2])))
        _keep_errors(errors, classifier, frame, box, y[-1:], pred[-1:])
        if progress:
            progress(i + 1, len(items))
    return _result(y, pred, size)


def evaluate(classifier, samples, progress=None, errors: list | None = None) -> dict:
    """``classifier(frame, boxes) -> (N, 4)`` on the labelled boxes of ``samples`` (don't-care
    boxes and boxes under 3 px skipped): accuracy overall and by the light's longer side, and the
    confusion matrix (rows true, columns predicted; red, yellow, green, off, and red_yellow for a
    classifier with that class, ``classifier.full``; else red+yellow counts as red). ``errors``:
    a list that receives (crop, caption, predicted state) of every misread light (needs
    ``classifier.crops``)."""
    ry = bool(getattr(classifier, "red_yellow", False))
    names = tuple(classifier.class_names) if ry else DETECTOR_CLASSES
    read = classifier.full if ry else classifier
    y, pred, size = [], [], []
    for i, s in enumerate(samples):
        keep, truth, sizes = labelled_lights(s, red_yellow=ry)
        if keep:
            frame = read_image(s.image)
            p = read(frame, s.boxes[keep])
            y += truth
            pred += [int(v) for v in p.argmax(1)]
            size += sizes
            _keep_errors(errors, classifier, frame, s.boxes[keep], truth, pred[-len(keep):], names)
        if progress:
            progress(i + 1, len(samples))
    return _result(y, pred, size, names)


def format_result(r: dict) -> str:
    acc = "-" if r["accuracy"] is None else f"{r['accuracy']:.3f}"
    lines = [f"lights {r['n']}  accuracy {acc}",
             "  by size: " + "  ".join(f"{k} {'-' if b['accuracy'] is None else format(b['accuracy'], '.3f')} (n={b['n']})"
                                       for k, b in r["by_size"].items()),
             "  confusion (rows true, columns predicted " + "/".join(r.get("classes", DETECTOR_CLASSES)) + "):"]
    for name, row in zip(r.get("classes", DETECTOR_CLASSES), r["confusion"]):
        lines.append(f"    {name:<10} " + " ".join(f"{v:6d}" for v in row))
    return "\n".join(lines)
