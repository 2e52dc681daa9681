"""Dataset readers and writers, all into one ``Sample`` type.

``read_dataset(path)`` recognises the format from the file (or pass ``fmt``); ``write_dataset``
writes this project's CSV, COCO JSON or YOLO txt, so any format converts to any other.
"""

from __future__ import annotations

from pathlib import Path

from tlr.datasets import bdd100k, bosch, coco, lisa, tlr_csv, voc, yolo
from tlr.datasets.sample import Sample
from tlr.errors import TlrError

READ_FORMATS = ("csv", "coco", "bdd100k", "bosch", "lisa", "voc", "yolo")
WRITE_FORMATS = ("csv", "coco", "yolo")


def detect_format(path: str | Path) -> str:
    """Name the format of ``path`` from its extension and first bytes."""
    path = Path(path)
    if not path.exists():
        raise TlrError(f"label file not found: {path}")
    if path.is_dir():
        if yolo.looks_like(path):
            return "yolo"
        if any(path.glob("*.xml")):
            return "voc"
        raise TlrError(f"{path}: a folder should hold classes.txt (YOLO) or .xml files (VOC)")
    suffix = path.suffix.lower()
    if suffix == ".csv":
        # anything that is not LISA's ';' file is read as this project's CSV, whose reader
        # names the missing columns
        return "lisa" if lisa.looks_like(path) else "csv"
    if suffix in (".yaml", ".yml"):
        return "bosch"
    if suffix == ".xml":
        return "voc"
    if suffix == ".json":
        doc = coco.load_json(path)
        if coco.looks_like(doc):
            return "coco"
        if bdd100k.looks_like(doc):
            return "bdd100k"
        raise TlrError(f"{path}: JSON is neither COCO (images/annotations) nor BDD100K (list of frames)")
    raise TlrError(f"{path}: unknown label format (expected .csv, .json, .yaml, .xml or a YOLO/VOC folder)")


def read_dataset(path: str | Path, fmt: str | None = None, images_root: str | Path | None = None) -> list[Sample]:
    """Read labels in any supported format. ``images_root`` overrides where images are looked up."""
    path = Path(path)
    fmt = fmt or detect_format(path)
    root = Path(images_root) if images_root else None
    if fmt == "csv":
        return tlr_csv.read(path)
    if fmt == "coco":
        return coco.read(path)
    if fmt == "yolo":
        return yolo.read(path)
    if fmt == "bdd100k":
        return bdd100k.read(path, root)
    if fmt == "bosch":
        return bosch.read(path, root)
    if fmt == "lisa":
        return lisa.read(path, root)
    if fmt == "voc":
        return voc.read(path, root)
    raise TlrError(f"unknown format {fmt!r}; expected one of {', '.join(READ_FORMATS)}")


def write_dataset(samples: list[Sample], path: str | Path, fmt: str) -> None:
    path = Path(path)
    if fmt == "csv":
        tlr_csv.write(samples, path)
    elif fmt == "coco":
        coco.write(samples, path)
    elif fmt == "yolo":
        yolo.write(samples, path)
    else:
        raise TlrError(f"cannot write format {fmt!r}; expected one of {', '.join(WRITE_FORMATS)}")


def filter_split(samples: list[Sample], split: str | None) -> list[Sample]:
    if split is None:
        return samples
    return [s for s in samples if s.split == split]


__all__ = ["Sample", "read_dataset", "write_dataset", "detect_format", "filter_split", "READ_FORMATS", "WRITE_FORMATS"]
