"""Atomic writes and image reading with one-line errors."""

from __future__ import annotations

import contextlib
import os
import tempfile
from pathlib import Path
from typing import Iterator

import cv2
import numpy as np

from tlr.errors import TlrError


@contextlib.contextmanager
def atomic_path(path: str | os.PathLike, suffix: str | None = None) -> Iterator[Path]:
    """Yield a temporary path beside ``path``; rename it onto ``path`` only if the block succeeds.

    A reader therefore sees the whole file or no file, never a half-written one.
    """
    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    fd, tmp = tempfile.mkstemp(prefix=f".{path.name}.", suffix=suffix or path.suffix, dir=path.parent)
    os.close(fd)
    tmp_path = Path(tmp)
    umask = os.umask(0)
    os.umask(umask)
    try:
        yield tmp_path
        if tmp_path.exists():
            os.chmod(tmp_path, 0o666 & ~umask)  # mkstemp makes 0600; give the file normal permissions
        os.replace(tmp_path, path)
    finally:
        if tmp_path.exists():
            tmp_path.unlink()


@contextlib.contextmanager
def staged_folder(folder: str | os.PathLike) -> Iterator[Path]:
    """Yield a hidden temporary folder inside ``folder``; when the block succeeds its files move
    into ``folder`` (each rename atomic), when it fails they are deleted: a failed command
    leaves none of its outputs behind."""
    import shutil

    folder = Path(folder)
    folder.mkdir(parents=True, exist_ok=True)
    tmp = Path(tempfile.mkdtemp(prefix=".tlr-partial-", dir=folder))
    try:
        yield tmp
        for p in sorted(tmp.iterdir()):
            os.replace(p, folder / p.name)
    finally:
        shutil.rmtree(tmp, ignore_errors=True)


def write_text(path: str | os.PathLike, text: str) -> None:
    with atomic_path(path) as tmp:
        tmp.write_text(text, encoding="utf-8")


def write_image(path: str | os.PathLike, image: np.ndarray, params: list[int] | None = None) -> None:
    path = Path(path)
    with atomic_path(path) as tmp:
        ok, buf = cv2.imencode(path.suffix or ".png", image, params or [])
        if not ok:
            raise TlrError(f"cannot encode image for {path}")
        tmp.write_bytes(buf.tobytes())


def read_image(path: str | os.PathLike) -> np.ndarray:
    """Read an image as BGR uint8 (H, W, 3); grey-scale images are expanded to 3 channels."""
    path = Path(path)
    if not path.is_file():
        raise TlrError(f"image not found: {path}")
    data = np.fromfile(str(path), dtype=np.uint8)
    image = cv2.imdecode(data, cv2.IMREAD_COLOR) if data.size else None
    if image is None:
        raise TlrError(f"cannot read image {path}: not a decodable image file")
    return image


def image_size(path: str | os.PathLike) -> tuple[int, int]:
    """(width, height) of an image file, decoding it (readers call this only when labels lack sizes)."""
    h, w = read_image(path).shape[:2]
    return w, h


IMAGE_SUFFIXES = (".jpg", ".jpeg", ".png", ".bmp", ".tif", ".tiff", ".webp")


def list_images(folder: str | os.PathLike) -> list[Path]:
    """Image files directly inside ``folder``, sorted by name."""
    folder = Path(folder)
    if not folder.is_dir():
        raise TlrError(f"not a folder: {folder}")
    return sorted(p for p in folder.iterdir() if p.suffix.lower() in IMAGE_SUFFIXES and p.is_file())
