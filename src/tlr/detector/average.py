"""``tlr average``: one checkpoint whose weights are the mean of several (a "model soup").

Fine-tuning runs that start from the same weights land in one basin of the loss, so the mean of
their weights is a model of its own that is usually better than each run (Wortsman et al. 2022,
"Model soups"); it costs nothing at run time, unlike an ensemble. Only the EMA weights (the ones
``tlr export`` exports) are averaged, batch-norm running statistics included; integer buffers
(batch counters) are taken from the first checkpoint. Checkpoints whose network differs
(variant, width, strides, input size, classes) are refused: their weights do not correspond.

``weights`` makes it a weighted mean; with a fine-tuned run and the weights it started from
(``init.pt``, which ``tlr train`` writes when ``train.init_from`` is set) it is WiSE-FT
(Wortsman et al. 2022, "Robust fine-tuning of zero-shot models"): interpolating towards the
starting weights keeps what they knew while keeping the fine-tuning's gains under distribution
shift.
"""

from __future__ import annotations

from pathlib import Path

import torch

from tlr.config import to_dict
from tlr.detector.export import load_checkpoint
from tlr.errors import TlrError
from tlr.io.files import atomic_path


def average_checkpoints(paths: list[str | Path], out: str | Path, weights: list[float] | None = None) -> dict:
    """Write the average (uniform, or by ``weights``, normalised) of the checkpoints' EMA weights
    to ``out`` and return it.

    The result is a tlr checkpoint (``tlr export`` reads it) carrying the first checkpoint's
    config and ``averaged_from``: the paths and training steps of its ingredients."""
    if len(paths) < 2:
        raise TlrError("tlr average needs at least two checkpoints")
    loaded = [load_checkpoint(p) for p in paths]
    _, exp0, ck0 = loaded[0]
    for (_, exp, ck), path in zip(loaded[1:], paths[1:]):
        if to_dict(exp.model) != to_dict(exp0.model):
            raise TlrError(f"{path}: its network ({to_dict(exp.model)}) differs from {paths[0]}'s; "
                           "only checkpoints of one architecture can be averaged")
        if ck.get("class_names") != ck0.get("class_names"):
            raise TlrError(f"{path}: class names {ck.get('class_names')} differ from {ck0.get('class_names')}")
    if weights is None:
        weights = [1.0] * len(paths)
    if len(weights) != len(paths) or any(w < 0 for w in weights) or sum(weights) <= 0:
        raise TlrError(f"--weights: one non-negative weight per checkpoint, not all 0; got {weights}")
    w = [float(x) / sum(weights) for x in weights]
    states = [model.state_dict() for model, _, _ in loaded]
    mean = {}
    for key, first in states[0].items():
        if first.is_floating_point():
            mean[key] = sum(s[key].double() * wi for s, wi in zip(states, w)).to(first.dtype)
        else:
            mean[key] = first.clone()
    result = {"model": mean, "config": ck0["config"], "class_names": ck0.get("class_names"),
              "code_version": ck0.get("code_version"), "step": None, "metrics": None,
              "averaged_from": [{"path": str(p), "step": ck.get("step"), "weight": wi}
                                for p, (_, _, ck), wi in zip(paths, loaded, w)]}
    out = Path(out)
    with atomic_path(out) as tmp:
        torch.save(result, tmp)
    return result
