"""This project's CSV (``../shared/data/*/labels.csv``): one row per box.

Columns: ``image,width,height,colour,orig_label,xmin,ymin,xmax,ymax,split``; ``image`` is
relative to the CSV's folder. A row with empty ``colour`` and box fields is an image without
boxes; ``colour == unknown`` is a don't-care box. Optional columns written by ``tlr synth``:
``track_id`` and ``flashing`` (0/1).
"""

from __future__ import annotations

import csv
import io
from pathlib import Path

from tlr.datasets._common import checked_box, number, require_file
from tlr.datasets.sample import Sample, SampleBuilder
from tlr.errors import TlrError
from tlr.io.files import write_text
from tlr.types import LightState

COLUMNS = ["image", "width", "height", "colour", "orig_label", "xmin", "ymin", "xmax", "ymax", "split"]
OPTIONAL = ["track_id", "flashing"]


def looks_like(path: Path) -> bool:
    if path.suffix.lower() != ".csv":
        return False
    with open(path, encoding="utf-8", errors="replace") as f:
        header = f.readline().strip().split(",")
    return set(COLUMNS[:9]) <= set(header)


def read(path: Path) -> list[Sample]:
    path = require_file(Path(path), "label file")
    root = path.parent
    builders: dict[str, SampleBuilder] = {}
    with open(path, newline="", encoding="utf-8") as f:
        reader = csv.DictReader(f)
        missing = [c for c in COLUMNS if c != "split" and c not in (reader.fieldnames or [])]
        if missing:
            raise TlrError(f"{path}: header should have columns {','.join(COLUMNS)}; missing {','.join(missing)}")
        for row in reader:
            where = f"{path}:{reader.line_num}"
            if None in row or any(v is None for v in row.values()):
                raise TlrError(f"{where}: expected {len(reader.fieldnames)} fields, found a different number")
            name = row["image"].strip()
            if not name:
                raise TlrError(f"{where}: empty 'image' field")
            w, h = int(number(row["width"], where, "width")), int(number(row["height"], where, "height"))
            b = builders.get(name)
            if b is None:
                attrs = {"split": row.get("split") or None, "source": str(path)}
                b = builders[name] = SampleBuilder(root / name, w, h, attrs)
            elif (b.width, b.height) != (w, h):
                raise TlrError(f"{where}: image {name} has size {w}x{h} here but {b.width}x{b.height} earlier")
            colour = row["colour"].strip()
            if not colour and not any(row[k].strip() for k in ("xmin", "ymin", "xmax", "ymax")):
                continue  # an image without boxes
            try:
                state = LightState.parse(colour or "unknown")
            except ValueError as e:
                raise TlrError(f"{where}: {e}") from None
            box = checked_box(*(number(row[k], where, k) for k in ("xmin", "ymin", "xmax", "ymax")), where)
            track = int(number(row["track_id"], where, "track_id")) if row.get("track_id", "").strip() else -1
            flashing = row.get("flashing", "").strip() in ("1", "true", "True")
            orig = row["orig_label"].strip() or state.label
            if orig == "red_yellow" and state is LightState.RED:
                state = LightState.RED_YELLOW
            b.add(box, state, orig, track, flashing)
    return [b.build() for b in builders.values()]


def _fmt(x: float) -> str:
    return f"{x:.2f}".rstrip("0").rstrip(".")


def write(samples: list[Sample], path: Path, split: str | None = None) -> None:
    """Write samples as this project's CSV; image paths are made relative to the CSV's folder."""
    path = Path(path)
    root = path.parent.resolve()
    has_tracks = any((s.track_ids >= 0).any() or s.flashing.any() for s in samples)
    cols = COLUMNS + (OPTIONAL if has_tracks else [])
    buf = io.StringIO()
    w = csv.writer(buf, lineterminator="\n")
    w.writerow(cols)
    for s in samples:
        try:
            name = Path(s.image).resolve().relative_to(root).as_posix()
        except ValueError:
            name = Path(s.image).resolve().as_posix()
        sp = split or s.split or ""
        rows = []
        for box, st, lab, tid, fl in zip(s.boxes, s.states, s.orig_labels, s.track_ids, s.flashing):
            state = LightState(int(st))
            colour = "red" if state is LightState.RED_YELLOW else state.label
            if state is LightState.RED_YELLOW:
                lab = "red_yellow"
            rows.append([colour, lab, *map(_fmt, box), sp] + ([str(tid), str(int(fl))] if has_tracks else []))
        for box in s.dontcare:
            rows.append(["unknown", "unknown", *map(_fmt, box), sp] + (["-1", "0"] if has_tracks else []))
        if not rows:
            rows.append(["", "", "", "", "", "", sp] + (["", ""] if has_tracks else []))
        for r in rows:
            w.writerow([name, s.width, s.height] + r)
    write_text(path, buf.getvalue())
