"""LISA Traffic Light Dataset ``frameAnnotationsBOX.csv`` (semicolon separated).

Columns: ``Filename;Annotation tag;Upper left corner X;Upper left corner Y;Lower right corner X;
Lower right corner Y;Origin file;Origin frame number;Origin track;Origin track frame number``.
Tags ``stop``/``go``/``warning`` and their ``Left`` variants (and ``goForward``) map to red/green/
yellow. LISA frames are 1280x960. Images are looked up by the file name's base name in
``images_root`` (default: the CSV's folder, or its ``frames/`` subfolder when that exists).
"""

from __future__ import annotations

import csv
from pathlib import Path

from tlr.datasets._common import checked_box, number, require_file
from tlr.datasets.sample import Sample, SampleBuilder
from tlr.errors import TlrError
from tlr.types import LightState

WIDTH, HEIGHT = 1280, 960
FIELDS = ["Filename", "Annotation tag", "Upper left corner X", "Upper left corner Y",
          "Lower right corner X", "Lower right corner Y"]
TAGS = {"stop": LightState.RED, "stopleft": LightState.RED, "go": LightState.GREEN, "goleft": LightState.GREEN,
        "goforward": LightState.GREEN, "warning": LightState.YELLOW, "warningleft": LightState.YELLOW}


def looks_like(path: Path) -> bool:
    if path.suffix.lower() != ".csv":
        return False
    with open(path, encoding="utf-8", errors="replace") as f:
        return f.readline().startswith("Filename;")


def read(path: Path, images_root: Path | None = None) -> list[Sample]:
    path = require_file(Path(path), "label file")
    root = Path(images_root) if images_root else (path.parent / "frames" if (path.parent / "frames").is_dir() else path.parent)
    builders: dict[str, SampleBuilder] = {}
    with open(path, newline="", encoding="utf-8") as f:
        reader = csv.DictReader(f, delimiter=";")
        missing = [c for c in FIELDS if c not in (reader.fieldnames or [])]
        if missing:
            raise TlrError(f"{path}: a LISA box file needs ';'-separated columns {', '.join(FIELDS)}; missing {', '.join(missing)}")
        for row in reader:
            where = f"{path}:{reader.line_num}"
            if any(row.get(c) is None for c in FIELDS):
                raise TlrError(f"{where}: expected {len(reader.fieldnames)} ';'-separated fields")
            name = Path(row["Filename"].strip()).name
            b = builders.setdefault(name, SampleBuilder(root / name, WIDTH, HEIGHT, {"origin": row.get("Origin file", "")}))
            tag = row["Annotation tag"].strip()
            if tag.lower() not in TAGS:
                raise TlrError(f"{where}: annotation tag should be one of stop, go, warning, stopLeft, goLeft, warningLeft, goForward; found {tag!r}")
            box = checked_box(*(number(row[c], where, c) for c in FIELDS[2:]), where)
            track = row.get("Origin track", "").strip()
            b.add(box, TAGS[tag.lower()], tag, int(track) if track.isdigit() else -1)
    return [b.build() for b in builders.values()]
