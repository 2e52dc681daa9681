"""Model files: a tlr ONNX model's metadata through ONNX Runtime (no torch, no onnx package), and
a training checkpoint (torch, imported only when called), each refused with one line when it is
missing, unreadable or of another kind."""

from __future__ import annotations

import json
from pathlib import Path

from tlr.errors import TlrError


def read_tlr_onnx(path: Path, fmt: str, what: str, export_command: str, threads: int = 1):
    """(metadata with JSON-decoded values, ONNX Runtime session on ``threads`` threads) of a
    tlr model whose ``tlr_format`` is ``fmt``; ``what`` names the kind in errors ("a tlr state
    classifier"), ``export_command`` the command that writes such a file."""
    import onnxruntime as ort

    opts = ort.SessionOptions()
    opts.intra_op_num_threads = threads
    opts.inter_op_num_threads = 1
    try:
        sess = ort.InferenceSession(str(path), opts, providers=["CPUExecutionProvider"])
    except Exception as e:   # ONNX Runtime raises several types for a corrupt or foreign file
        raise TlrError(f"{path}: not a loadable ONNX model ({str(e).splitlines()[0][:120]})") from None
    raw = sess.get_modelmeta().custom_metadata_map
    if raw.get("tlr_format") is None:
        raise TlrError(f"{path}: an ONNX model without tlr metadata (export it with '{export_command}')")
    meta = {k: json.loads(v) for k, v in raw.items()}
    if meta["tlr_format"] != fmt:
        raise TlrError(f"{path}: model format {meta['tlr_format']!r}, not {what} ({fmt!r}; export it with "
                       f"'{export_command}')")
    return meta, sess


def read_checkpoint(path: str | Path, schema, what: str):
    """(checkpoint dict, its config as a ``schema`` dataclass) of a tlr training checkpoint."""
    import torch

    from tlr.config import from_dict

    path = Path(path)
    if not path.is_file():
        raise TlrError(f"checkpoint not found: {path}")
    try:
        ck = torch.load(path, map_location="cpu", weights_only=False)
    except Exception as e:  # torch raises many types for a corrupt or foreign file
        raise TlrError(f"{path}: not a readable PyTorch checkpoint ({type(e).__name__})") from None
    if not isinstance(ck, dict) or "model" not in ck or "config" not in ck:
        raise TlrError(f"{path}: not {what} checkpoint (expected 'model' and 'config' entries)")
    return ck, from_dict(schema, ck["config"], f"{path}:config")


def load_weights(model, state: dict, path: str | Path):
    """``model`` with ``state`` loaded, in eval mode; weights that do not fit are one line."""
    try:
        model.load_state_dict(state)
    except RuntimeError:  # missing, unexpected or mis-shaped tensors
        raise TlrError(f"{path}: its weights do not fit the network its config describes") from None
    return model.eval()
