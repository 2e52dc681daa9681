"""YOLO txt: one ``labels/<stem>.txt`` per image, lines ``class cx cy w h`` normalised to [0, 1].

A YOLO folder holds ``classes.txt`` (or ``obj.names``), one class name per line, and either an
``images.txt`` list of image paths (relative to the folder) or an ``images/`` tree whose label
files sit in the mirrored ``labels/`` tree. Class names map to light states; other names
(e.g. ``unknown``) are don't-care boxes. Image sizes are read from the images.
"""

from __future__ import annotations

import os
from pathlib import Path

from tlr.datasets._common import checked_box, number
from tlr.datasets.sample import Sample, SampleBuilder
from tlr.errors import TlrError
from tlr.io.files import IMAGE_SUFFIXES, image_size, write_text
from tlr.types import LightState

CLASS_FILES = ("classes.txt", "obj.names")


def looks_like(path: Path) -> bool:
    return path.is_dir() and any((path / n).is_file() for n in CLASS_FILES)


def _classes(root: Path) -> list[str]:
    for n in CLASS_FILES:
        if (root / n).is_file():
            names = [l.strip() for l in (root / n).read_text(encoding="utf-8").splitlines() if l.strip()]
            if not names:
                raise TlrError(f"{root / n}: class list is empty")
            return names
    raise TlrError(f"{root}: a YOLO folder needs classes.txt or obj.names")


def _label_for(root: Path, image: Path) -> Path:
    parts = list(image.relative_to(root).parts) if image.is_relative_to(root) else [image.name]
    if "images" in parts:
        parts[parts.index("images")] = "labels"
        return (root.joinpath(*parts)).with_suffix(".txt")
    beside = image.with_suffix(".txt")
    return beside if beside.exists() else root / "labels" / (image.stem + ".txt")


def read(path: Path) -> list[Sample]:
    root = Path(path)
    if not root.is_dir():
        raise TlrError(f"a YOLO dataset is a folder; not a folder: {root}")
    names = _classes(root)
    if (root / "images.txt").is_file():
        images = [root / l.strip() for l in (root / "images.txt").read_text(encoding="utf-8").splitlines() if l.strip()]
    else:
        images = sorted(p for p in root.rglob("*") if p.suffix.lower() in IMAGE_SUFFIXES)
    mapping = {}
    if (root / "labels.map").is_file():  # written by write(): image path -> label stem
        for line in (root / "labels.map").read_text(encoding="utf-8").splitlines():
            if "\t" in line:
                rel, stem = line.rsplit("\t", 1)
                mapping[rel] = root / "labels" / f"{stem}.txt"
    samples = []
    for image in images:
        w, h = image_size(image)
        b = SampleBuilder(image, w, h, {"source": str(root)})
        label = mapping.get(os.path.relpath(image, root)) or _label_for(root, image)
        if label.exists():
            for ln, line in enumerate(label.read_text(encoding="utf-8").splitlines(), start=1):
                if not line.strip():
                    continue
                where = f"{label}:{ln}"
                fields = line.split()
                if len(fields) != 5:
                    raise TlrError(f"{where}: expected 'class cx cy w h' (5 fields), found {len(fields)}")
                cls = int(number(fields[0], where, "class"))
                if not 0 <= cls < len(names):
                    raise TlrError(f"{where}: class {cls} is not in the {len(names)} classes of the class list")
                cx, cy, bw, bh = (number(v, where, k) for v, k in zip(fields[1:], ("cx", "cy", "w", "h")))
                if not all(0 <= v <= 1 for v in (cx, cy, bw, bh)):
                    raise TlrError(f"{where}: coordinates should be normalised to [0, 1], found {line.strip()!r}")
                box = checked_box((cx - bw / 2) * w, (cy - bh / 2) * h, (cx + bw / 2) * w, (cy + bh / 2) * h, where)
                try:
                    state = LightState.parse(names[cls])
                except ValueError:
                    state = LightState.UNKNOWN
                b.add(box, state, names[cls])
        samples.append(b.build())
    return samples


def write(samples: list[Sample], path: Path) -> None:
    """Write ``classes.txt``, ``images.txt`` (paths relative to the folder) and ``labels/*.txt``."""
    root = Path(path)
    names = ["red", "yellow", "green", "off", "red_yellow", "unknown"]
    (root / "labels").mkdir(parents=True, exist_ok=True)
    listing, used = [], set()
    for i, s in enumerate(samples):
        stem = Path(s.image).stem
        if stem in used:
            stem = f"{i:06d}_{stem}"
        used.add(stem)
        lines = []
        items = [(b, LightState(int(st)).label) for b, st in zip(s.boxes, s.states)]
        items += [(b, "unknown") for b in s.dontcare]
        for box, label in items:
            x1, y1, x2, y2 = (float(v) for v in box)
            lines.append(f"{names.index(label)} {(x1 + x2) / 2 / s.width:.6f} {(y1 + y2) / 2 / s.height:.6f} "
                         f"{(x2 - x1) / s.width:.6f} {(y2 - y1) / s.height:.6f}")
        write_text(root / "labels" / f"{stem}.txt", "\n".join(lines) + ("\n" if lines else ""))
        # The label file is found from the image name, so list the image under a link-free relative path.
        listing.append((stem, os.path.relpath(Path(s.image).resolve(), root.resolve())))
    write_text(root / "images.txt", "\n".join(p for _, p in listing) + "\n")
    # images.txt entries may sit outside the folder; record which label belongs to which image.
    write_text(root / "labels.map", "\n".join(f"{p}\t{stem}" for stem, p in listing) + "\n")
    write_text(root / "classes.txt", "\n".join(names) + "\n")
