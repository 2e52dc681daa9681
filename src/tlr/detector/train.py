"""``tlr train --config FILE``: one linear training function (nanoGPT style).

Runs on one process, or on several through ``torchrun`` (DistributedDataParallel: gloo on CPU,
nccl on GPUs). bf16 autocast and channels_last on CPU, EMA weights, warm-up then cosine
learning rate, checkpoints that carry the resolved config, resume, a progress bar, a JSONL log.
"""

from __future__ import annotations

import copy
import json
import logging
import math
import os
import time
from pathlib import Path

import numpy as np
import torch

from tlr import __version__
from tlr.config import to_dict
from tlr.datasets import filter_split, read_dataset
from tlr.detector.config import DetectorExperiment
from tlr.detector.data import CropDataset, collate
from tlr.detector.loss import detector_loss
from tlr.detector.model import Detector
from tlr.detector.postprocess import Letterbox, postprocess, to_input_tensor
from tlr.errors import TlrError
from tlr.types import DETECTOR_CLASSES, Detections

log = logging.getLogger(__name__)


def prepare_samples(exp: DetectorExperiment, out: Path, rank: int = 0):
    """The training samples: each labels file's split, plus synthetic stills generated once into
    ``out/synth*`` (reused when present)."""
    from tlr.synth.generator import SynthConfig, write_synth

    d = exp.data
    samples = []
    for path in d.labels:
        samples += filter_split(read_dataset(path), d.split)
    jobs = []
    if d.synth_stills:
        jobs.append(("synth", SynthConfig(width=d.synth_width, height=d.synth_height, frames=d.synth_stills,
                                             seed=exp.train.seed + 101, mode="stills"), None, None))
    if d.synth_paste:
        if not (d.paste_crops and d.paste_backgrounds):
            raise TlrError("data.synth_paste needs data.paste_crops and data.paste_backgrounds")
        jobs.append(("synth_paste", SynthConfig(width=d.synth_width, height=d.synth_height, frames=d.synth_paste,
                                                   seed=exp.train.seed + 202, mode="stills"),
                     d.paste_backgrounds, d.paste_crops))
    for name, cfg, bgs, crops in jobs:
        folder = out / name
        if rank == 0 and not (folder / "labels.csv").exists():
            log.info("generating %d synthetic stills into %s", cfg.frames, folder)
            write_synth(cfg, folder, backgrounds=bgs, crops=crops)
        if torch.distributed.is_initialized():
            torch.distributed.barrier()
        samples += read_dataset(folder / "labels.csv")
    if not samples:
        raise TlrError("no training samples: data.labels is empty and no synthetic data was asked for")
    return samples


class TorchPredictor:
    """Full-frame inference with a torch model, decoded by the shared numpy post-processing."""

    def __init__(self, model: Detector, exp: DetectorExperiment, score_threshold: float):
        self.model, self.exp, self.score_threshold = model, exp, score_threshold

    @torch.no_grad()
    def __call__(self, frame: np.ndarray) -> Detections:
        m = self.exp.model
        lb = Letterbox.fit(frame.shape[1], frame.shape[0], m.input_width, m.input_height)
        x = torch.from_numpy(to_input_tensor(lb.apply(frame, m.input_width, m.input_height)))
        outs = [o[0].float().numpy() for o in self.model(x)]
        d = self.exp.detect
        return postprocess(outs, self.model.strides, lb, score_threshold=self.score_threshold,
                           nms_iou=d.nms_iou, max_detections=d.max_detections)


def save_checkpoint(path: Path, model, ema, optimizer, step: int, exp: DetectorExperiment, metrics: dict | None) -> None:
    tmp = path.with_suffix(".tmp")
    torch.save({"model": ema.state_dict(), "raw_model": model.state_dict(), "optimizer": optimizer.state_dict(),
                "step": step, "config": to_dict(exp), "class_names": list(DETECTOR_CLASSES),
                "code_version": __version__, "metrics": metrics}, tmp)
    os.replace(tmp, path)


def bf16_is_fast(device: torch.device) -> bool:
    """Whether bf16 autocast pays on ``device``: always on a GPU; on a CPU only with native bf16
    (AMX or AVX-512 BF16, which oneDNN reports). Without it bf16 is emulated: measured 6.3 s a step
    against 0.59 s in float32 on an AVX2 CPU (docs/detector.md)."""
    if device.type != "cpu":
        return True
    try:
        return bool(torch.ops.mkldnn._is_mkldnn_bf16_supported())
    except (AttributeError, RuntimeError):
        return False


def train(exp: DetectorExperiment, *, resume: bool = False, max_steps: int | None = None, evaluate=None) -> Path:
    """Train, checkpointing to ``exp.train.out``; returns the last checkpoint's path.
    ``evaluate(predict, samples, score_threshold=) -> metrics`` (``tlr.eval.detection.
    evaluate_detector``, passed in by the caller so that training does not depend on the
    evaluation layer) scores the EMA weights on ``train.val_labels``; None: no validation."""
    tc = exp.train
    # -- 1. processes: one, or one per torchrun worker
    world = int(os.environ.get("WORLD_SIZE", "1"))
    rank = int(os.environ.get("RANK", "0"))
    if world > 1 and not torch.distributed.is_initialized():
        torch.distributed.init_process_group(backend="nccl" if torch.cuda.is_available() else "gloo")
    device = torch.device(f"cuda:{int(os.environ.get('LOCAL_RANK', 0))}" if torch.cuda.is_available() else "cpu")
    if tc.threads:
        torch.set_num_threads(tc.threads)
    torch.manual_seed(tc.seed + rank)
    out = Path(tc.out)
    out.mkdir(parents=True, exist_ok=True)

    # -- 2. data: label files + synthetic stills, random light-centred crops
    samples = prepare_samples(exp, out, rank)
    total_steps = tc.epochs * tc.steps_per_epoch if max_steps is None else max_steps
    dataset = CropDataset(samples, exp.data, exp.model, tc.steps_per_epoch * tc.batch_size, seed=tc.seed * 1000 + rank)
    loader_kw = dict(batch_size=tc.batch_size, shuffle=False, collate_fn=collate, num_workers=tc.workers,
                     persistent_workers=tc.workers > 0, drop_last=True)
    val_samples = []
    for path in tc.val_labels:
        val_samples += filter_split(read_dataset(path), tc.val_split)
    if tc.val_limit:
        val_samples = val_samples[:: max(1, len(val_samples) // tc.val_limit)][: tc.val_limit]

    # -- 3. model, EMA copy, optimiser (no weight decay on norms and biases)
    model = Detector(exp.model).to(device)
    if tc.channels_last:
        model = model.to(memory_format=torch.channels_last)
    ema = copy.deepcopy(model).eval()
    for p in ema.parameters():
        p.requires_grad_(False)
    decay, no_decay = [], []
    for name, p in model.named_parameters():
        (no_decay if p.ndim <= 1 else decay).append(p)
    optimizer = torch.optim.AdamW([{"params": decay, "weight_decay": tc.weight_decay},
                                   {"params": no_decay, "weight_decay": 0.0}], lr=tc.lr)
    step = 0
    last = out / "last.pt"
    if resume and last.exists():
        ck = torch.load(last, map_location=device, weights_only=False)
        model.load_state_dict(ck["raw_model"]); ema.load_state_dict(ck["model"])
        optimizer.load_state_dict(ck["optimizer"]); step = ck["step"]
        log.info("resumed from %s at step %d", last, step)
    elif tc.init_from:
        if tc.init_from == "shipped":   # the detector this package ships (an ONNX export)
            from tlr.detector.runtime import DEFAULT_MODEL
            path = DEFAULT_MODEL
        else:
            path = Path(tc.init_from)
        if not path.is_file():
            raise TlrError(f"train.init_from: checkpoint not found: {path}")
        if path.suffix == ".onnx":   # an exported model: folded batch norms re-inflated on training crops
            from tlr.detector.from_onnx import detector_from_onnx
            calib, _ = collate([dataset[i] for i in range(32)])
            _, _, ck = detector_from_onnx(path, calib)
        else:
            ck = torch.load(path, map_location=device, weights_only=False)
        try:
            model.load_state_dict(ck["model"]); ema.load_state_dict(ck["model"])
        except (KeyError, RuntimeError) as e:
            raise TlrError(f"train.init_from: {path} does not fit this model config ({str(e).splitlines()[0]})") from None
        log.info("initialised from %s (its step %s); fresh optimiser and schedule", path, ck.get("step"))
        if rank == 0:   # the starting weights, for interpolating back towards them (tlr average --weights)
            save_checkpoint(out / "init.pt", model, ema, optimizer, 0, exp, None)
    net = torch.nn.parallel.DistributedDataParallel(model) if world > 1 else model
    bf16 = tc.bf16 and bf16_is_fast(device)
    if tc.bf16 and not bf16:
        log.warning("train.bf16: this CPU has no native bf16 (AMX or AVX-512 BF16), where bf16 is several "
                    "times slower than float32; training in float32")

    def lr_at(s: int) -> float:  # linear warm-up, then cosine to 5 %
        if s < tc.warmup_steps:
            return tc.lr * (s + 1) / tc.warmup_steps
        t = (s - tc.warmup_steps) / max(1, total_steps - tc.warmup_steps)
        return tc.lr * (0.05 + 0.95 * 0.5 * (1 + math.cos(math.pi * min(1.0, t))))

    logf = open(out / "log.jsonl", "a") if rank == 0 else None
    try:
        from tqdm import tqdm
        bar = tqdm(total=total_steps, initial=step, disable=rank != 0, dynamic_ncols=True)
    except ImportError:
        bar = None
    strides = model.strides
    t_start = time.time()
    metrics = None
    # -- 4. the loop: epochs of steps_per_epoch batches
    while step < total_steps:
        epoch = step // tc.steps_per_epoch
        dataset.set_epoch(epoch)
        loader = torch.utils.data.DataLoader(dataset, **loader_kw)
        net.train()
        for images, targets in loader:
            if step >= total_steps:
                break
            for g in optimizer.param_groups:
                g["lr"] = lr_at(step)
            images = images.to(device)
            if tc.channels_last:
                images = images.contiguous(memory_format=torch.channels_last)
            with torch.autocast(device.type, dtype=torch.bfloat16, enabled=bf16):
                outputs = net(images)
            loss, parts = detector_loss([o.float() for o in outputs], targets, strides, exp.loss)
            optimizer.zero_grad(set_to_none=True)
            loss.backward()
            torch.nn.utils.clip_grad_norm_(model.parameters(), 10.0)
            optimizer.step()
            # EMA: e = d e + (1 - d) w, with d ramping up over the first steps
            d = tc.ema_decay * (1 - math.exp(-(step + 1) / 500))
            with torch.no_grad():
                for e, w in zip(ema.state_dict().values(), model.state_dict().values()):
                    if e.dtype.is_floating_point:
                        e.mul_(d).add_(w.detach(), alpha=1 - d)
                    else:
                        e.copy_(w)
            step += 1
            if bar is not None:
                bar.update(1)
                bar.set_postfix(loss=f"{loss.item():.3f}", lr=f"{lr_at(step):.1e}")
            if logf and step % 20 == 0:
                logf.write(json.dumps({"step": step, "loss": loss.item(), **parts, "lr": lr_at(step),
                                       "elapsed_s": round(time.time() - t_start, 1)}) + "\n")
                logf.flush()
        # -- 5. end of epoch: validate the EMA weights, checkpoint
        if rank == 0:
            save_checkpoint(last, model, ema, optimizer, step, exp, metrics)  # before validation, which can be slow
            epoch_done = step // tc.steps_per_epoch
            if evaluate and val_samples and (epoch_done % tc.val_every == 0 or step >= total_steps):
                ema.eval()
                predictor = TorchPredictor(ema, exp, exp.detect.min_score_for_ap)
                metrics = evaluate(predictor, val_samples, score_threshold=exp.detect.score_threshold)
                metrics = {k: metrics[k] for k in ("precision", "recall", "f1", "ap50", "ap", "state_accuracy", "recall_by_height")}
                logf.write(json.dumps({"step": step, "epoch": epoch_done, "val": metrics,
                                       "elapsed_s": round(time.time() - t_start, 1)}) + "\n")
                logf.flush()
                log.info("epoch %d val %s", epoch_done, metrics)
            save_checkpoint(last, model, ema, optimizer, step, exp, metrics)
        if world > 1:
            torch.distributed.barrier()
    if bar is not None:
        bar.close()
    if logf:
        logf.write(json.dumps({"done": True, "step": step, "train_time_s": round(time.time() - t_start, 1)}) + "\n")
        logf.close()
    if world > 1:
        torch.distributed.destroy_process_group()
    return last
