"""``tlr train-classifier``: train the state classifier on crops of labelled lights, export it
to ONNX, and write its card (accuracy on the val lights' labelled boxes).

Every labelled light becomes a patch (a square of 2.5 times its longer side around it, at most
64 px, area-averaged down); each training view is a crop of that patch around a jittered box,
sometimes shrunk first to look like the same light further away (real heads teach the small
sizes that way, not only the synthetic ones), with brightness, contrast, noise, blur and a
left-right flip. Never a hue shift: hue is the label.
"""

from __future__ import annotations

import json
import logging
import math
import time
from dataclasses import asdict, dataclass
from pathlib import Path

import cv2
import numpy as np
import torch
import torch.nn.functional as F

from tlr import __version__
from tlr.augment import camera_colour
from tlr.classifier.config import ClassifierExperiment
from tlr.classifier.crops import PAD_VALUE, crop_square, network_input, square_around
from tlr.classifier.evaluate import HEIGHT_BINS, crop_folder, evaluate, labelled_lights
from tlr.classifier.model import StateNet
from tlr.classifier.runtime import FORMAT, StateClassifier
from tlr.datasets import filter_split, read_dataset
from tlr.errors import TlrError
from tlr.io.files import atomic_path, read_image
from tlr.io.models import load_weights, read_checkpoint
from tlr.types import DETECTOR_CLASSES

log = logging.getLogger(__name__)
PATCH_CONTEXT = 2.5
PATCH_MAX = 64


@dataclass
class Patches:
    """Lights cut out for training: ``images`` (list of uint8 BGR squares), ``boxes`` (N, 4) in
    patch pixels, ``labels`` (N,) class ids, ``heights`` (N,) the light's longer side in frame
    pixels, ``real`` (N,) bool."""

    images: list
    boxes: np.ndarray
    labels: np.ndarray
    heights: np.ndarray
    real: np.ndarray

    def __len__(self) -> int:
        return len(self.images)


def _patch(frame: np.ndarray, box: np.ndarray, border: int) -> tuple[np.ndarray, np.ndarray]:
    x1, y1, x2, y2 = (float(v) for v in box)
    x0, y0, n = square_around(box, PATCH_CONTEXT, 4)
    H, W = frame.shape[:2]
    pad = max(0, -x0, -y0, x0 + n - W, y0 + n - H)
    src = cv2.copyMakeBorder(frame, pad, pad, pad, pad, border, value=(PAD_VALUE,) * 3) if pad else frame
    patch = src[y0 + pad:y0 + pad + n, x0 + pad:x0 + pad + n]
    b = np.array([x1 - x0, y1 - y0, x2 - x0, y2 - y0], np.float32)
    if n > PATCH_MAX:
        patch = cv2.resize(patch, (PATCH_MAX, PATCH_MAX), interpolation=cv2.INTER_AREA)
        b *= PATCH_MAX / n
    return np.ascontiguousarray(patch), b


def class_names(exp: ClassifierExperiment) -> tuple[str, ...]:
    return DETECTOR_CLASSES + (("red_yellow",) if exp.red_yellow else ())


def collect_patches(samples, *, min_height: float, real: bool, red_yellow: bool = False) -> Patches:
    images, boxes, labels, heights = [], [], [], []
    for s in samples:
        keep, classes, sizes = labelled_lights(s, min_height, red_yellow)
        if not keep:
            continue
        frame = read_image(s.image)
        for j in keep:
            p, b = _patch(frame, s.boxes[j], cv2.BORDER_CONSTANT)
            images.append(p); boxes.append(b)
        labels += classes
        heights += sizes
    return Patches(images, np.asarray(boxes, np.float32).reshape(-1, 4), np.asarray(labels, np.int64),
                   np.asarray(heights, np.float32), np.full(len(images), real))


def collect_crop_folder(folder: str | Path) -> Patches:
    """Single-light crops whose whole image is the light (``red/ yellow/ green/ [off/]``); the
    context around them is their own border, repeated."""
    images, boxes, labels, heights = [], [], [], []
    for path, cls in crop_folder(folder):
        img = read_image(path)
        h, w = img.shape[:2]
        p, b = _patch(img, np.array([0, 0, w, h], np.float32), cv2.BORDER_REPLICATE)
        images.append(p); boxes.append(b); labels.append(cls); heights.append(float(max(h, w)))
    return Patches(images, np.asarray(boxes, np.float32), np.asarray(labels, np.int64),
                   np.asarray(heights, np.float32), np.ones(len(images), bool))


def concat(parts: list[Patches]) -> Patches:
    parts = [p for p in parts if len(p)]
    if not parts:
        raise TlrError("no training lights: data.labels, data.crop_folders and data.synth_stills gave none")
    return Patches(sum((p.images for p in parts), []), np.concatenate([p.boxes for p in parts]),
                   np.concatenate([p.labels for p in parts]), np.concatenate([p.heights for p in parts]),
                   np.concatenate([p.real for p in parts]))


def training_view(p: Patches, i: int, exp: ClassifierExperiment, rng: np.random.Generator) -> np.ndarray:
    """One augmented ``size`` x ``size`` BGR crop of light ``i``."""
    d = exp.data
    img, box = p.images[i], p.boxes[i].copy()
    long_side = float(max(box[2] - box[0], box[3] - box[1]))
    # as the same light further away: shrink the patch so its longer side is smaller
    if rng.random() < d.shrink_prob and p.heights[i] > d.shrink_min_px * 1.5:
        target = math.exp(rng.uniform(math.log(d.shrink_min_px), math.log(p.heights[i])))
        f = target / long_side   # the patch may already hold the light smaller than the frame did
        if f < 1:
            m = max(3, int(round(img.shape[0] * f)))
            f = m / img.shape[0]
            img = cv2.resize(img, (m, m), interpolation=cv2.INTER_AREA)
            box *= f
            long_side *= f
    c = (box[:2] + box[2:]) / 2 + rng.normal(0, d.jitter, 2) * long_side
    half = (box[2:] - box[:2]) / 2 * math.exp(rng.normal(0, d.scale_jitter))
    crop = crop_square(img, np.concatenate([c - half, c + half]), d.size, d.context).astype(np.float32)
    crop = camera_colour(crop, rng, white_balance=d.white_balance, gamma=d.gamma, saturation=d.saturation)
    crop = (crop - 128) * (1 + rng.uniform(-d.contrast, d.contrast)) + 128 + rng.uniform(-d.brightness, d.brightness) * 255
    if rng.random() < d.blur:
        crop = cv2.GaussianBlur(crop, (0, 0), rng.uniform(0.4, 0.9))
    if d.noise > 0:
        crop += rng.standard_normal((d.size, d.size, 1), dtype=np.float32) * rng.uniform(0, d.noise)
    if rng.random() < d.flip:
        crop = crop[:, ::-1]
    return np.clip(crop, 0, 255)


def sampling_weights(p: Patches, real_share: float) -> np.ndarray:
    """Real and synthetic lights in the given shares; within each, classes weighted by
    1/sqrt(count) (yellow and off are rare but not to be learnt from a handful repeated)."""
    w = np.zeros(len(p), np.float64)
    groups = [(p.real, real_share), (~p.real, 1 - real_share)]
    if not p.real.any() or p.real.all():
        groups = [(np.ones(len(p), bool), 1.0)]
    for mask, share in groups:
        if not mask.any():
            continue
        counts = np.bincount(p.labels[mask]).astype(np.float64)
        cw = np.where(counts > 0, 1 / np.sqrt(np.maximum(counts, 1)), 0)
        g = cw[p.labels] * mask
        w += share * g / g.sum()
    return w / w.sum()


def prepare(exp: ClassifierExperiment, out: Path) -> Patches:
    from tlr.synth.generator import SynthConfig, write_synth

    d = exp.data
    parts = []
    for path in d.labels:
        parts.append(collect_patches(filter_split(read_dataset(path), d.split), min_height=d.min_height, real=True,
                                     red_yellow=exp.red_yellow))
    for folder in d.crop_folders:
        parts.append(collect_crop_folder(folder))
    if d.synth_stills:
        folder = out / f"synth_{d.synth_seed}_{d.synth_stills}"
        if not (folder / "labels.csv").exists():
            log.info("generating %d synthetic stills into %s", d.synth_stills, folder)
            # the generator's defaults, as `tlr synth --mode stills --seed S --frames N` writes them
            write_synth(SynthConfig(frames=d.synth_stills, seed=d.synth_seed, mode="stills"), folder)
        parts.append(collect_patches(read_dataset(folder / "labels.csv"), min_height=d.min_height, real=False,
                                     red_yellow=exp.red_yellow))
    return concat(parts)


def train(exp: ClassifierExperiment, *, max_steps: int | None = None) -> Path:
    """Train, write ``OUT/classifier.pt`` (weights + config) and ``OUT/log.jsonl``; returns the
    checkpoint path."""
    exp.data.validate()
    t = exp.train
    out = Path(t.out)
    out.mkdir(parents=True, exist_ok=True)
    torch.manual_seed(t.seed)
    torch.set_num_threads(t.threads)
    patches = prepare(exp, out)
    names = class_names(exp)
    counts = {names[k]: int(n) for k, n in enumerate(np.bincount(patches.labels, minlength=len(names)))}
    log.info("%d training lights (%d real): %s", len(patches), int(patches.real.sum()), counts)
    weights = sampling_weights(patches, exp.data.real_share)
    model = StateNet(exp.width, len(names)).to(memory_format=torch.channels_last)
    opt = torch.optim.AdamW(model.parameters(), lr=t.lr, weight_decay=t.weight_decay)
    total = t.epochs * t.steps_per_epoch if max_steps is None else min(max_steps, t.epochs * t.steps_per_epoch)
    rng = np.random.default_rng(t.seed)
    start = time.time()
    with open(out / "log.jsonl", "w") as logf:
        for step in range(total):
            lr = t.lr * 0.5 * (1 + math.cos(math.pi * step / max(1, total)))
            for g in opt.param_groups:
                g["lr"] = lr
            idx = rng.choice(len(patches), t.batch_size, p=weights)
            x = torch.from_numpy(network_input(np.stack([training_view(patches, int(i), exp, rng) for i in idx])))
            y = torch.from_numpy(patches.labels[idx])
            model.train()
            loss = F.cross_entropy(model(x.contiguous(memory_format=torch.channels_last)), y, label_smoothing=0.05)
            opt.zero_grad(set_to_none=True)
            loss.backward()
            opt.step()
            if step % 50 == 0 or step == total - 1:
                logf.write(json.dumps({"step": step, "loss": float(loss.detach()), "lr": lr, "s": round(time.time() - start, 1)}) + "\n")
                logf.flush()
                log.info("step %d/%d loss %.4f", step, total, float(loss.detach()))
    path = out / "classifier.pt"
    with atomic_path(path) as tmp:
        torch.save({"model": model.state_dict(), "config": asdict(exp), "steps": total,
                    "train_lights": counts, "code_version": __version__}, tmp)
    return path


def load_checkpoint(path: str | Path) -> tuple[StateNet, ClassifierExperiment]:
    ck, exp = read_checkpoint(path, ClassifierExperiment, "a tlr classifier")
    return load_weights(StateNet(exp.width, len(class_names(exp))), ck["model"], path), exp


def export_crop_net(model, size: int, meta: dict, out: str | Path, what: str) -> dict:
    """Write ``model`` (a network on ``size`` x ``size`` crops) as ONNX with a dynamic batch axis
    and ``meta`` (values JSON-encoded), refused unless ONNX Runtime reproduces PyTorch."""
    import onnx
    import onnxruntime as ort

    model.eval()
    x = torch.rand(5, 3, size, size)
    with atomic_path(out) as tmp:
        torch.onnx.export(model, x, str(tmp), input_names=["crops"], output_names=["logits"],
                          dynamic_axes={"crops": {0: "n"}, "logits": {0: "n"}}, opset_version=17, dynamo=False)
        m = onnx.load(str(tmp))
        for k, v in meta.items():
            m.metadata_props.append(onnx.StringStringEntryProto(key=k, value=json.dumps(v)))
        onnx.save(m, str(tmp))
        sess = ort.InferenceSession(str(tmp), providers=["CPUExecutionProvider"])
        with torch.no_grad():
            ref = model(x).numpy()
        diff = float(np.abs(sess.run(None, {"crops": x.numpy()})[0] - ref).max())
        if diff > 1e-3:
            raise TlrError(f"exported {what} differs from PyTorch by {diff:.2e}")
    return {"max_abs_diff": diff}


def export_onnx(checkpoint: str | Path, out: str | Path) -> dict:
    """ONNX with a dynamic batch axis and metadata (``tlr_format``, ``tlr_input_size``,
    ``tlr_context``, ``tlr_class_names``, ``tlr_config``), checked against PyTorch."""
    model, exp = load_checkpoint(checkpoint)
    meta = {"tlr_format": FORMAT, "tlr_input_size": exp.data.size, "tlr_context": exp.data.context,
            "tlr_class_names": list(class_names(exp)), "tlr_config": asdict(exp), "tlr_code_version": __version__}
    return export_crop_net(model, exp.data.size, meta, out, "classifier")


def _val_sets(exp: ClassifierExperiment) -> list[tuple[str, list]]:
    from tlr.synth.generator import SynthConfig, write_synth

    t = exp.train
    sets = [(str(p), filter_split(read_dataset(p), t.val_split)) for p in t.val_labels]
    if t.val_synth_stills:
        folder = Path(t.out) / f"synth_val_{exp.data.synth_seed + 1}_{t.val_synth_stills}"
        if not (folder / "labels.csv").exists():
            write_synth(SynthConfig(frames=t.val_synth_stills, seed=exp.data.synth_seed + 1, mode="stills",
                                    flashing_prob=0.2), folder)
        sets.append((f"synthetic stills (seed {exp.data.synth_seed + 1})", read_dataset(folder / "labels.csv")))
    return sets


def write_card(model_path: str | Path, exp: ClassifierExperiment, config_path: str | Path,
               out: str | None = None) -> Path:
    """``<model>.md`` beside the model: command, data, and the measured val accuracy."""
    model_path = Path(model_path)
    results = {name: evaluate(StateClassifier(model_path), samples) for name, samples in _val_sets(exp)}
    ck, _ = read_checkpoint(Path(exp.train.out) / "classifier.pt", ClassifierExperiment, "a tlr classifier")
    lines = [f"# State classifier `{model_path.name}`", "",
             f"Command: `tlr train-classifier --config {config_path}{f' --out {out}' if out else ''} --export {model_path}`", "",
             f"A {sum(p.numel() for p in StateNet(exp.width, len(class_names(exp))).parameters()):,}-parameter CNN on "
             f"{exp.data.size}x{exp.data.size} crops ({exp.data.context}x the box's longer side), "
             f"{ck['steps']} steps of {exp.train.batch_size}; {model_path.stat().st_size / 1e6:.2f} MB.", "",
             "Training lights: " + ", ".join(f"{k} {v}" for k, v in ck["train_lights"].items()) +
             f" from {', '.join(list(exp.data.labels) + list(exp.data.crop_folders)) or 'no real set'} "
             f"(split {exp.data.split}) and {exp.data.synth_stills} synthetic stills (seed {exp.data.synth_seed}).", "",
             "Accuracy on the labelled boxes of the val sets (don't-care skipped):", "",
             "| set | lights | accuracy | " + " | ".join(f"{lo}-{hi if hi < 10 ** 6 else ''} px" for lo, hi in HEIGHT_BINS) + " |",
             "|---|---|---|" + "---|" * len(HEIGHT_BINS)]
    for name, r in results.items():
        cells = [f"{b['accuracy']:.3f} (n={b['n']})" if b["accuracy"] is not None else "-" for b in r["by_size"].values()]
        acc = f"{r['accuracy']:.3f}" if r["accuracy"] is not None else "-"
        lines.append(f"| {name} | {r['n']} | {acc} | " + " | ".join(cells) + " |")
    lines += ["", f"Confusion (rows true, columns predicted: {', '.join(class_names(exp))}):", ""]
    for name, r in results.items():
        lines.append(f"- {name}: {r['confusion']}")
    card = model_path.with_suffix(".md")
    with atomic_path(card) as tmp:
        tmp.write_text("\n".join(lines) + "\n")
    with atomic_path(model_path.with_suffix(".json")) as tmp:
        tmp.write_text(json.dumps(results, indent=1))
    return card
