"""An exported detector (``tlr export``'s ONNX) back into trainable PyTorch weights, so a shipped
model can be fine-tuned (``train.init_from: model.onnx``) without its training checkpoint.

Export folds every batch norm into the convolution before it (``W' = W g / sqrt(v + eps)``,
``b' = beta - m g / sqrt(v + eps)``), so the ONNX file holds one weight and one bias per conv.
Loading ``W'`` with an identity batch norm reproduces the network exactly in eval mode, but in
train mode batch norm normalises by the *batch* statistics and the function would change at the
first step. So the batch norms are re-inflated from data: with ``y = W' * x`` measured on
calibration images (channel mean ``mu``, variance ``s2``), setting running mean ``mu``, running
variance ``s2``, ``gamma = sqrt(s2 + eps)`` and ``beta = b' + mu`` gives

    BN(y) = (y - mu) / sqrt(s2 + eps) * gamma + beta = y + b'

in eval mode exactly, and in train mode up to how far a batch's statistics stray from the
calibration set's. The import is checked: PyTorch must reproduce ONNX Runtime's outputs.
"""

from __future__ import annotations

import logging
from pathlib import Path

import numpy as np
import torch
from torch import nn

from tlr.config import from_dict
from tlr.detector.config import DetectorExperiment
from tlr.detector.model import Detector
from tlr.errors import TlrError

log = logging.getLogger(__name__)


def _conv_bn_pairs(model: Detector) -> list[tuple[nn.Conv2d, nn.BatchNorm2d | None]]:
    """Every convolution in execution order, with the batch norm that follows it (or None)."""
    convs: list[nn.Conv2d] = []
    hooks = [m.register_forward_pre_hook(lambda mod, _: convs.append(mod)) for m in model.modules()
             if isinstance(m, nn.Conv2d)]
    with torch.no_grad():
        model.eval()(torch.zeros(1, 3, 64, 64))
    for h in hooks:
        h.remove()
    following = {}
    for seq in model.modules():
        if isinstance(seq, nn.Sequential):
            for a, b in zip(seq, list(seq)[1:]):
                if isinstance(a, nn.Conv2d) and isinstance(b, nn.BatchNorm2d):
                    following[id(a)] = b
    return [(c, following.get(id(c))) for c in convs]


def _onnx_convs(proto) -> list[tuple[np.ndarray, np.ndarray | None]]:
    from onnx import numpy_helper

    inits = {i.name: numpy_helper.to_array(i) for i in proto.graph.initializer}
    out = []
    for node in proto.graph.node:
        if node.op_type == "Conv":
            w = inits.get(node.input[1])
            b = inits.get(node.input[2]) if len(node.input) > 2 else None
            if w is None:
                raise TlrError("ONNX detector: a convolution's weight is not a constant; not a tlr export")
            out.append((w, b))
    return out


def detector_from_onnx(path: str | Path, calibration: torch.Tensor) -> tuple[Detector, DetectorExperiment, dict]:
    """(model in eval mode, its experiment config, a checkpoint-like dict) rebuilt from an ONNX
    file written by ``tlr export``. ``calibration``: (N, 3, H, W) float RGB in [0, 1], images
    like the training crops, whose statistics re-inflate the batch norms."""
    import onnx

    from tlr.detector.runtime import FORMAT
    from tlr.io.models import read_tlr_onnx

    path = Path(path)
    meta, sess = read_tlr_onnx(path, FORMAT, "a tlr detector", "tlr export")
    exp = from_dict(DetectorExperiment, meta["tlr_config"], f"{path}:tlr_config")
    model = Detector(exp.model)
    pairs = _conv_bn_pairs(model)
    onnx_convs = _onnx_convs(onnx.load(str(path)))
    if len(pairs) != len(onnx_convs):
        raise TlrError(f"{path}: {len(onnx_convs)} convolutions, the network of its config has {len(pairs)}")
    for (conv, bn), (w, b) in zip(pairs, onnx_convs):
        if tuple(conv.weight.shape) != w.shape:
            raise TlrError(f"{path}: a convolution of shape {w.shape} where the network has {tuple(conv.weight.shape)}")
        with torch.no_grad():
            conv.weight.copy_(torch.from_numpy(np.array(w)))
            if bn is None:
                conv.bias.copy_(torch.from_numpy(np.array(b)))
    # batch-norm re-inflation: each folded conv's own output statistics on the calibration images
    stats: dict[int, tuple[torch.Tensor, torch.Tensor]] = {}

    def record(mod, _inp, out):
        stats[id(mod)] = (out.mean((0, 2, 3)), out.var((0, 2, 3), unbiased=False))

    bias = {id(bn): torch.from_numpy(np.array(b)) for (c, bn), (_w, b) in zip(pairs, onnx_convs) if bn is not None}
    for _c, bn in pairs:
        if bn is not None:
            bn.reset_running_stats()
            with torch.no_grad():   # identity: BN(y) = y + b' in eval mode while measuring
                bn.weight.fill_(1.0)
                bn.weight.mul_(torch.sqrt(torch.tensor(1.0 + bn.eps)))
                bn.bias.copy_(bias[id(bn)])
    hooks = [c.register_forward_hook(record) for c, bn in pairs if bn is not None]
    with torch.no_grad():
        model.eval()(calibration)
    for h in hooks:
        h.remove()
    with torch.no_grad():
        for c, bn in pairs:
            if bn is None:
                continue
            mu, s2 = stats[id(c)]
            bn.running_mean.copy_(mu)
            bn.running_var.copy_(s2)
            bn.weight.copy_(torch.sqrt(s2 + bn.eps))
            bn.bias.copy_(bias[id(bn)] + mu)
    # check: PyTorch reproduces ONNX Runtime on a calibration image
    x = calibration[:1].numpy()
    ref = sess.run(None, {sess.get_inputs()[0].name: x})
    with torch.no_grad():
        got = [o.numpy() for o in model.eval()(calibration[:1])]
    diff = max(float(np.abs(r - g).max()) for r, g in zip(ref, got))
    scale = max(float(np.abs(r).max()) for r in ref)
    if diff > 1e-3 * max(1.0, scale):
        raise TlrError(f"{path}: the rebuilt network differs from the ONNX model by {diff:.2e}; import refused")
    log.info("rebuilt %s as PyTorch weights (largest output difference %.1e)", path, diff)
    ck = {"model": model.state_dict(), "step": meta.get("tlr_train_step"), "config": meta["tlr_config"],
          "class_names": meta.get("tlr_class_names"), "imported_from": str(path)}
    return model, exp, ck
