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


def _normalised(weights: list[float] | None, n: int, what: str) -> list[float]:
    """``weights`` (None: equal) for ``n`` ingredients, summing to 1; refused in one line otherwise."""
    if weights is None:
        weights = [1.0] * n
    if len(weights) != n or any(w < 0 for w in weights) or sum(weights) <= 0:
        raise TlrError(f"--weights: one non-negative weight per {what}, not all 0; got {weights}")
    return [float(x) / sum(weights) for x in weights]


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
    w = _normalised(weights, len(paths), "checkpoint")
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


def average_exported(paths: list[str | Path], out: str | Path, weights: list[float] | None = None) -> dict:
    """Write the (weighted) mean of exported detectors' weights to the ONNX file ``out`` and
    return its ``averaged_from`` record.

    Export folds every batch norm into its convolution, so this is the mean of the folded
    weights: for runs fine-tuned from one start it stays close to the mean of the networks (a
    soup of runs whose checkpoints are gone). The models must be one graph (the same nodes and
    weight shapes: one architecture, exported by one tlr); the first model's metadata (its
    operating point and pyramid included) is kept, with ``tlr_averaged_from`` added and its
    training step and val metrics dropped."""
    import json

    import numpy as np
    import onnx
    from onnx import numpy_helper

    from tlr.detector.export import FORMAT
    from tlr.io.models import read_tlr_onnx

    if len(paths) < 2:
        raise TlrError("tlr average needs at least two models")
    for p in paths:
        read_tlr_onnx(Path(p), FORMAT, "a tlr detector", "tlr export")   # one-line refusal of a foreign file
    protos = [onnx.load(str(p)) for p in paths]
    ops0 = [n.op_type for n in protos[0].graph.node]
    inits = [{t.name: t for t in m.graph.initializer} for m in protos]
    for p, m, init in zip(paths[1:], protos[1:], inits[1:]):
        same = [n.op_type for n in m.graph.node] == ops0 and init.keys() == inits[0].keys() and all(
            tuple(init[k].dims) == tuple(inits[0][k].dims) for k in init)
        if not same:
            raise TlrError(f"{p}: its graph differs from {paths[0]}'s; only models of one architecture can be averaged")
    w = _normalised(weights, len(paths), "model")
    result = protos[0]
    for t in result.graph.initializer:
        first = numpy_helper.to_array(t)
        if first.dtype.kind != "f":
            continue
        mean = sum(numpy_helper.to_array(init[t.name]).astype(np.float64) * wi for init, wi in zip(inits, w))
        t.CopyFrom(numpy_helper.from_array(mean.astype(first.dtype), t.name))
    record = [{"path": str(p), "weight": wi} for p, wi in zip(paths, w)]
    # the first model's training step and val metrics are not the mean's: dropped
    keep = [(p.key, p.value) for p in result.metadata_props if p.key not in ("tlr_train_step", "tlr_metrics", "tlr_averaged_from")]
    del result.metadata_props[:]
    for k, v in keep + [("tlr_averaged_from", json.dumps(record))]:
        entry = result.metadata_props.add()
        entry.key, entry.value = k, v
    with atomic_path(Path(out)) as tmp:
        onnx.save(result, str(tmp))
    return {"averaged_from": record}
