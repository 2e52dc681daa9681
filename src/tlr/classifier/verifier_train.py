"""``tlr train-verifier``: train the light verifier (``tlr.classifier.verifier``), export it to
ONNX with its operating point, and write its card.

Lights: the labelled boxes of the training sets, cut out and augmented exactly as for the state
classifier (``tlr.classifier.train``: jitter, shrinking, brightness, contrast, noise, blur,
flips). Background: the detector's own detections on the same images that overlap no labelled
light by 0.4 IoU or more and touch no don't-care box (``background_boxes``): the things that fool
it, and its boxes on real lights that are placed badly (on one lamp, around two heads, down the
pole), cut out the same way but never shrunk (a false positive is at the size where it fooled
the detector). Those include real lights that the labels left out (DTLD boxes only unoccluded
3-lamp vehicle heads). With ``negatives.clean_threshold``, training runs in two rounds: a first
verifier learns against the background of the sources that box every light only (the synthetic
stills and ``negatives.exhaustive``), and the other sources' background boxes that it calls a
light at that probability or more are dropped before the second, the one kept.
"""

from __future__ import annotations

import hashlib
import json
import logging
import math
import time
from dataclasses import asdict, replace
from pathlib import Path

import cv2
import numpy as np
import torch
import torch.nn.functional as F

from tlr import __version__
from tlr.classifier.config import VerifierExperiment
from tlr.classifier.crops import network_input
from tlr.classifier.model import StateNet
from tlr.classifier.train import (
    Patches,
    _patch,
    collect_crop_folder,
    collect_patches,
    concat,
    export_crop_net,
    sampling_weights,
    training_view,
)
from tlr.classifier.verifier import VERIFIER_FORMAT, LightVerifier
from tlr.datasets import filter_split, read_dataset
from tlr.errors import TlrError
from tlr.io.files import atomic_path, read_image
from tlr.io.models import load_weights, read_checkpoint

log = logging.getLogger(__name__)
CLASS_NAMES = ("background", "light")


def _detector(exp: VerifierExperiment):
    from tlr.detector.runtime import DetectorRuntime

    # every candidate box, as the shipped verifiers were trained (the runtime's thinning of boxes
    # inside boxes, one_box, came later and is left out of the recipe)
    return DetectorRuntime(exp.negatives.detector, threads=exp.train.threads, verifier="none", one_box=1.5)


def background_boxes(boxes: np.ndarray, truth: np.ndarray, dontcare: np.ndarray, max_iou: float) -> np.ndarray:
    """Which of ``boxes`` (N, 4) are background: IoU under ``max_iou`` with every labelled light
    (``truth``), and clear of every don't-care box (IoU under 0.1, less than a quarter inside
    one). A boolean mask (N,)."""
    from tlr.boxes import ioa_matrix, iou_matrix

    boxes = np.asarray(boxes, np.float32).reshape(-1, 4)
    keep = np.ones(len(boxes), bool)
    if len(truth):
        keep &= iou_matrix(boxes, truth).max(1) < max_iou
    if len(dontcare):
        keep &= (iou_matrix(boxes, dontcare).max(1) < 0.1) & (ioa_matrix(boxes, dontcare).max(1) < 0.25)
    return keep


def mined_patches(det, samples, score_threshold: float, max_iou: float, real: bool) -> Patches:
    """Background patches: ``det``'s detections at ``score_threshold`` or more on ``samples``
    that are background by ``background_boxes``."""
    images, boxes = [], []
    for s in samples:
        frame = read_image(s.image)
        d = det(frame, score_threshold=score_threshold)
        if not len(d):
            continue
        f = s.width / frame.shape[1]   # labels in their own size
        for b in d.xyxy[background_boxes(d.xyxy * f, s.boxes, s.dontcare, max_iou)]:
            p, pb = _patch(frame, b, cv2.BORDER_CONSTANT)
            images.append(p); boxes.append(pb)
    boxes = np.asarray(boxes, np.float32).reshape(-1, 4)
    return Patches(images, boxes, np.zeros(len(images), np.int64),
                   np.maximum(boxes[:, 2] - boxes[:, 0], boxes[:, 3] - boxes[:, 1]), np.full(len(images), real))


def prepare(exp: VerifierExperiment, out: Path) -> tuple[Patches, Patches, np.ndarray]:
    """(lights, background) patches, and which background boxes come from a source whose every
    light is boxed (``negatives.exhaustive`` and the synthetic stills); the lights keep their state
    classes as labels and the background the index of its source (both for balanced sampling)."""
    from tlr.synth.generator import SynthConfig, write_synth

    d, det = exp.data, _detector(exp)
    lights, background = [], []
    exhaustive = {str(Path(p)) for p in exp.negatives.exhaustive}
    sets = [(filter_split(read_dataset(p), d.split), True, str(Path(p)) in exhaustive) for p in d.labels]
    if d.synth_stills:
        folder = out / f"synth_{d.synth_seed}_{d.synth_stills}"
        if not (folder / "labels.csv").exists():
            log.info("generating %d synthetic stills into %s", d.synth_stills, folder)
            write_synth(SynthConfig(frames=d.synth_stills, seed=d.synth_seed, mode="stills"), folder)
        sets.append((read_dataset(folder / "labels.csv"), False, True))
    sure = []
    for samples, real, complete in sets:
        lights.append(collect_patches(samples, min_height=d.min_height, real=real))
        mined = mined_patches(det, samples, exp.negatives.score_threshold, exp.negatives.max_iou, real)
        log.info("%d lights, %d mined background boxes", len(lights[-1]), len(mined))
        if len(mined):
            background.append(mined)
            sure.append(np.full(len(mined), complete))
    for folder in d.crop_folders:
        lights.append(collect_crop_folder(folder))
    pos = concat(lights)   # labels: their states (sampling is balanced by state); all are lights
    if not background:
        raise TlrError("the detector made no false positives on the training images at "
                       f"negatives.score_threshold {exp.negatives.score_threshold}: nothing to verify against")
    for k, b in enumerate(background):   # the background's labels say which source it came from (for balancing)
        b.labels[:] = k
    return pos, concat(background), np.concatenate(sure)


def _subset(p: Patches, keep: np.ndarray) -> Patches:
    idx = np.nonzero(keep)[0]
    labels = np.unique(p.labels[idx], return_inverse=True)[1].astype(np.int64)   # sources stay 0..k-1
    return Patches([p.images[i] for i in idx], p.boxes[idx], labels, p.heights[idx], p.real[idx])


def crop_probability(model: StateNet, crops: np.ndarray) -> np.ndarray:
    """(N,) the model's probability of a light for each (S, S, 3) BGR crop (eval mode, no grad)."""
    model.eval()
    if not len(crops):
        return np.zeros(0, np.float32)
    with torch.no_grad():
        return torch.softmax(model(torch.from_numpy(network_input(crops))), 1)[:, 1].numpy()


def light_probability(model: StateNet, p: Patches, size: int, context: float) -> np.ndarray:
    """(N,) the model's probability of a light for each patch's box, on the run-time crop."""
    from tlr.classifier.crops import crop_square

    out = [crop_probability(model, np.stack([crop_square(p.images[i], p.boxes[i], size, context)
                                             for i in range(start, min(len(p), start + 512))]))
           for start in range(0, len(p), 512)]
    return np.concatenate(out) if out else np.zeros(0, np.float32)


def train(exp: VerifierExperiment, *, max_steps: int | None = None, patches=None) -> Path:
    """Train; write ``OUT/verifier.pt`` (weights + config) and ``OUT/log.jsonl``; return the checkpoint.
    With ``negatives.clean_threshold``, a first round against the certain background only decides
    which of the other background boxes are lights the labels left out (``OUT/round1.jsonl``).
    ``patches``: what ``prepare`` returned for this experiment's data (variants of one training
    set without mining it again: benchmarks/verifier_ablation.py)."""
    exp.data.validate()
    exp.negatives.validate()
    if not 0 < exp.operating_point < 1:
        raise TlrError(f"operating_point must be in (0, 1), got {exp.operating_point}")
    if exp.blur_min_px < 0 or exp.blur_sigma < 0:
        raise TlrError(f"blur_min_px and blur_sigma must be >= 0, got {exp.blur_min_px} and {exp.blur_sigma}")
    unknown = {str(Path(p)) for p in exp.negatives.exhaustive} - {str(Path(p)) for p in exp.data.labels}
    if unknown:
        raise TlrError(f"negatives.exhaustive names files that are not in data.labels: {', '.join(sorted(unknown))}")
    t = exp.train
    out = Path(t.out)
    out.mkdir(parents=True, exist_ok=True)
    torch.manual_seed(t.seed)
    torch.set_num_threads(t.threads)
    pos, neg, sure = prepare(exp, out) if patches is None else patches
    log.info("%d lights (%d real), %d background boxes (%d real)", len(pos), int(pos.real.sum()), len(neg),
             int(neg.real.sum()))
    total = t.epochs * t.steps_per_epoch if max_steps is None else min(max_steps, t.epochs * t.steps_per_epoch)
    dropped = 0
    if exp.negatives.clean_threshold is not None and not sure.all():
        if not sure.any():
            raise TlrError("negatives.clean_threshold needs background from an exhaustive source "
                           "(negatives.exhaustive or data.synth_stills)")
        first = _fit(exp, pos, _subset(neg, sure), total, out / "round1.jsonl")
        prob = light_probability(first, _subset(neg, ~sure), exp.data.size, exp.data.context)
        drop = np.zeros(len(neg), bool)
        drop[np.nonzero(~sure)[0][prob >= exp.negatives.clean_threshold]] = True
        dropped = int(drop.sum())
        log.info("round 1: %d of %d background boxes of partly labelled sources called lights at >= %g: dropped",
                 dropped, int((~sure).sum()), exp.negatives.clean_threshold)
        neg = _subset(neg, ~drop)
    torch.manual_seed(t.seed)
    model = _fit(exp, pos, neg, total, out / "log.jsonl")
    path = out / "verifier.pt"
    with atomic_path(path) as tmp:
        torch.save({"model": model.state_dict(), "config": asdict(exp), "steps": total,
                    "train_boxes": {"light": len(pos), "background": len(neg),
                                    "light_real": int(pos.real.sum()), "background_real": int(neg.real.sum()),
                                    "background_dropped": dropped},
                    "detector": _detector_id(exp), "code_version": __version__}, tmp)
    return path


def _fit(exp: VerifierExperiment, pos: Patches, neg: Patches, total: int, log_path: Path) -> StateNet:
    """``total`` steps of AdamW with a cosine schedule on lights against ``neg``; the log to ``log_path``."""
    t = exp.train
    # lights: states and real/synthetic balanced as for the classifier; background: each source
    # the same share, or real and synthetic halves
    wp = sampling_weights(pos, exp.data.real_share)
    if exp.negatives.balance == "source":
        counts = np.bincount(neg.labels).astype(np.float64)
        wn = 1 / counts[neg.labels]
        wn /= wn.sum()
    else:
        wn = sampling_weights(replace(neg, labels=np.zeros(len(neg), np.int64)), exp.data.real_share)
    views = training_views(exp)
    model = StateNet(exp.width, len(CLASS_NAMES)).to(memory_format=torch.channels_last)
    opt = torch.optim.AdamW(model.parameters(), lr=t.lr, weight_decay=t.weight_decay)
    n_neg = max(1, min(t.batch_size - 1, int(round(t.batch_size * exp.negatives.share))))
    rng = np.random.default_rng(t.seed)
    start = time.time()
    with open(log_path, "w") as logf:
        for step in range(total):
            lr = t.lr * 0.5 * (1 + math.cos(math.pi * step / max(1, total)))
            for g in opt.param_groups:
                g["lr"] = lr
            ip = rng.choice(len(pos), t.batch_size - n_neg, p=wp)
            ineg = rng.choice(len(neg), n_neg, p=wn)
            x = np.stack([training_view(pos, int(i), views[0], rng) for i in ip] +
                         [training_view(neg, int(i), views[1], rng) for i in ineg])
            y = torch.tensor([1] * len(ip) + [0] * n_neg)
            model.train()
            loss = F.cross_entropy(model(torch.from_numpy(network_input(x)).contiguous(memory_format=torch.channels_last)),
                                   y, label_smoothing=0.05)
            opt.zero_grad(set_to_none=True)
            loss.backward()
            opt.step()
            if step % 50 == 0 or step == total - 1:
                logf.write(json.dumps({"step": step, "loss": float(loss.detach()), "lr": lr,
                                       "s": round(time.time() - start, 1)}) + "\n")
                logf.flush()
                log.info("step %d/%d loss %.4f", step, total, float(loss.detach()))
    return model


def training_views(exp: VerifierExperiment):
    """(the lights' view, the background's view) for ``training_view``: the background is never
    shown smaller (a false positive is at the size where it fooled the detector) unless
    ``negatives.shrink``."""
    background = exp.data if exp.negatives.shrink else replace(exp.data, shrink_prob=0.0)
    return _as_classifier_experiment(exp, exp.data), _as_classifier_experiment(exp, background)


def _as_classifier_experiment(exp: VerifierExperiment, data):
    """A ClassifierExperiment-shaped view for ``training_view`` (it reads ``exp.data``)."""
    from tlr.classifier.config import ClassifierExperiment

    return ClassifierExperiment(width=exp.width, data=data)


def _detector_id(exp: VerifierExperiment) -> dict:
    from tlr.detector.runtime import DEFAULT_MODEL

    path = Path(exp.negatives.detector) if exp.negatives.detector else DEFAULT_MODEL
    return {"file": path.name, "sha256": hashlib.sha256(path.read_bytes()).hexdigest()}


def load_checkpoint(path: str | Path) -> tuple[StateNet, VerifierExperiment, dict]:
    ck, exp = read_checkpoint(path, VerifierExperiment, "a tlr verifier")
    return load_weights(StateNet(exp.width, len(CLASS_NAMES)), ck["model"], path), exp, ck


#: the settings of a verifier that only act at run time: a trained checkpoint can be exported
#: with other values of them (``tlr train-verifier --checkpoint``)
RUNTIME_FIELDS = ("operating_point", "blur_min_px", "blur_sigma", "fusion", "zoom")


def _training_differences(a: VerifierExperiment, b: VerifierExperiment) -> list[str]:
    """The training settings (not ``RUNTIME_FIELDS``, nor where the run wrote or how many threads
    it used) in which ``a`` and ``b`` differ, dotted."""
    def flat(x, prefix=""):
        out = {}
        for k, v in x.items():
            if isinstance(v, dict):
                out.update(flat(v, f"{prefix}{k}."))
            else:
                out[f"{prefix}{k}"] = list(v) if isinstance(v, tuple) else v
        return out
    skip = set(RUNTIME_FIELDS) | {"train.out", "train.threads"}
    fa, fb = flat(asdict(a)), flat(asdict(b))
    return sorted(k for k in fa.keys() | fb.keys()
                  if k not in skip and not any(k.startswith(f + ".") for f in skip) and fa.get(k) != fb.get(k))


def export_onnx(checkpoint: str | Path, out: str | Path, runtime: VerifierExperiment | None = None) -> dict:
    """ONNX with a dynamic batch axis and metadata (``tlr_format``, ``tlr_input_size``,
    ``tlr_context``, ``tlr_class_names``, ``tlr_operating_point``, ``tlr_blur``, ``tlr_fusion``, ``tlr_zoom``,
    ``tlr_detector``, ``tlr_config``), checked against PyTorch. ``runtime``: an experiment whose
    run-time settings (``RUNTIME_FIELDS``) replace the checkpoint's; its training settings must be
    the checkpoint's (refused in one line naming those that differ)."""
    model, exp, ck = load_checkpoint(checkpoint)
    if runtime is not None:
        diff = _training_differences(exp, runtime)
        if diff:
            raise TlrError(f"{checkpoint}: trained with other settings than the config ({', '.join(diff[:6])}"
                           f"{', ...' if len(diff) > 6 else ''}); only {', '.join(RUNTIME_FIELDS)} may differ")
        exp = replace(exp, **{k: getattr(runtime, k) for k in RUNTIME_FIELDS})
    f = exp.fusion
    meta = {"tlr_format": VERIFIER_FORMAT, "tlr_input_size": exp.data.size, "tlr_context": exp.data.context,
            "tlr_class_names": list(CLASS_NAMES), "tlr_operating_point": exp.operating_point,
            "tlr_blur": [exp.blur_min_px, exp.blur_sigma],
            "tlr_fusion": [f.weight, f.weight_big, f.from_px, f.to_px], "tlr_zoom": asdict(exp.zoom),
            "tlr_detector": ck["detector"], "tlr_train_boxes": ck["train_boxes"], "tlr_config": asdict(exp),
            "tlr_code_version": __version__}
    return export_crop_net(model, exp.data.size, meta, out, "verifier")


def _cleaning(exp: VerifierExperiment, meta: dict) -> str:
    n = meta["tlr_train_boxes"].get("background_dropped", 0)
    if exp.negatives.clean_threshold is None:
        return ""
    sure = ", ".join(exp.negatives.exhaustive + (("the synthetic stills",) if exp.data.synth_stills else ()))
    return (f", less {n} that a first round trained against the background of the sources that box every light "
            f"({sure}) called lights at >= {exp.negatives.clean_threshold} (lights the labels left out)")


def write_card(model_path: str | Path, exp: VerifierExperiment, config_path: str | Path, out: str | None = None,
               checkpoint: str | Path | None = None) -> Path:
    """``<model>.md`` beside the model: command, data, and the detector's precision, recall and
    F1 on the val sets with and without the verifier, each at its own operating point.
    ``checkpoint``: the model was exported from it (``--checkpoint``), not trained by the command."""
    from tlr.detector.runtime import DetectorRuntime
    from tlr.eval.detection import evaluate_detector

    model_path = Path(model_path)
    meta = LightVerifier(model_path).meta
    alone = DetectorRuntime(exp.negatives.detector, threads=exp.train.threads, verifier="none")
    both = DetectorRuntime(exp.negatives.detector, threads=exp.train.threads, verifier=model_path)
    lines = [f"# Light verifier `{model_path.name}`", "",
             (f"Command: `tlr train-verifier --config {config_path}{f' --out {out}' if out else ''} --export {model_path}`"
              if checkpoint is None else
              f"Commands: `tlr train-verifier --config {config_path} --out {Path(checkpoint).parent}` (training), then "
              f"`tlr train-verifier --config {config_path} --checkpoint {checkpoint} --export {model_path}` (this file: "
              f"the checkpoint's weights with the config's run-time settings, {', '.join(RUNTIME_FIELDS)})"), "",
             f"The state classifier's network ({sum(p.numel() for p in StateNet(exp.width, 2).parameters()):,} "
             f"parameters) with two classes, on {exp.data.size}x{exp.data.size} crops ({exp.data.context}x the box's "
             f"longer side); {model_path.stat().st_size / 1e6:.2f} MB. Fused score {exp.fusion.describe()}; "
             f"{exp.zoom.describe()}; operating point {exp.operating_point} (chosen on the never-seen set: docs/detector.md).", "",
             f"Trained on {meta['tlr_train_boxes']['light']} lights ({meta['tlr_train_boxes']['light_real']} real) and "
             f"{meta['tlr_train_boxes']['background']} background boxes ({meta['tlr_train_boxes']['background_real']} "
             f"real): the false positives at score >= {exp.negatives.score_threshold} of `{meta['tlr_detector']['file']}` "
             f"(sha256 {meta['tlr_detector']['sha256'][:12]}) on {', '.join(exp.data.labels) or 'no real set'} "
             f"(split {exp.data.split}) and {exp.data.synth_stills} synthetic stills{_cleaning(exp, meta)}.", "",
             "| set | detector alone P / R / F1 (at its threshold) | with the verifier P / R / F1 |", "|---|---|---|"]
    results = {}
    for path in exp.train.val_labels:
        samples = filter_split(read_dataset(path), exp.train.val_split)
        a = evaluate_detector(lambda f: alone(f, score_threshold=0.01), samples, score_threshold=alone.score_threshold)
        b = evaluate_detector(lambda f: both(f, score_threshold=0.01), samples, score_threshold=both.score_threshold)
        results[str(path)] = {"detector": a, "verified": b}
        lines.append(f"| {path} ({exp.train.val_split}) | {a['precision']:.3f} / {a['recall']:.3f} / {a['f1']:.3f} "
                     f"({alone.score_threshold}) | {b['precision']:.3f} / {b['recall']:.3f} / {b['f1']:.3f} |")
    card = model_path.with_suffix(".md")
    with atomic_path(card) as tmp:
        tmp.write_text("\n".join(lines) + "\n")
    with atomic_path(model_path.with_suffix(".json")) as tmp:
        tmp.write_text(json.dumps({k: {kk: {m: v[m] for m in ("tp", "fp", "fn", "precision", "recall", "f1")}
                                       for kk, v in r.items()} for k, r in results.items()}, indent=1))
    return card

