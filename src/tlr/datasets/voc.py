"""Pascal VOC XML, one file per image (as used by S2TLD).

``<annotation><filename/><size><width/><height/></size><object><name/><difficult/>
<bndbox><xmin/><ymin/><xmax/><ymax/></bndbox></object>...</annotation>``. S2TLD names are
``red``, ``yellow``, ``green``, ``off`` and ``wait_on`` (a waiting-countdown light, no colour
state: don't-care); ``difficult`` objects are don't-care too. PATH is one ``.xml`` or a folder of
them; an image is found beside the XML, in a sibling ``JPEGImages/`` folder, or in ``images_root``.
"""

from __future__ import annotations

import xml.etree.ElementTree as ET
from pathlib import Path

from tlr.datasets._common import checked_box, number
from tlr.datasets.sample import Sample, SampleBuilder
from tlr.errors import TlrError
from tlr.types import LightState


def _text(node, tag: str, where: str) -> str:
    child = node.find(tag)
    if child is None or child.text is None:
        raise TlrError(f"{where}: missing <{tag}>")
    return child.text.strip()


def _find_image(xml: Path, filename: str, images_root: Path | None) -> Path:
    candidates = [Path(images_root) / filename] if images_root else []
    candidates += [xml.parent / filename, xml.parent.parent / "JPEGImages" / filename]
    return next((c for c in candidates if c.exists()), candidates[0])


def read_one(xml: Path, images_root: Path | None = None) -> Sample:
    try:
        root = ET.parse(xml).getroot()
    except ET.ParseError as e:
        raise TlrError(f"{xml}: not valid XML ({e})") from None
    if root.tag != "annotation":
        raise TlrError(f"{xml}: expected a VOC <annotation> root, found <{root.tag}>")
    size = root.find("size")
    if size is None:
        raise TlrError(f"{xml}: missing <size>")
    w = int(number(_text(size, "width", str(xml)), str(xml), "width"))
    h = int(number(_text(size, "height", str(xml)), str(xml), "height"))
    b = SampleBuilder(_find_image(xml, _text(root, "filename", str(xml)), images_root), w, h, {})
    for j, obj in enumerate(root.findall("object")):
        where = f"{xml}: object {j}"
        name = _text(obj, "name", where)
        bb = obj.find("bndbox")
        if bb is None:
            raise TlrError(f"{where}: missing <bndbox>")
        box = checked_box(*(number(_text(bb, k, where), where, k) for k in ("xmin", "ymin", "xmax", "ymax")), where)
        try:
            state = LightState.parse(name)
        except ValueError:
            state = LightState.UNKNOWN  # wait_on and other non-colour objects
        difficult = obj.find("difficult")
        if difficult is not None and (difficult.text or "").strip() == "1":
            state = LightState.UNKNOWN
        b.add(box, state, name)
    return b.build()


def read(path: Path, images_root: Path | None = None) -> list[Sample]:
    path = Path(path)
    files = sorted(path.glob("*.xml")) if path.is_dir() else [path]
    if not files:
        raise TlrError(f"{path}: no .xml files in this folder")
    return [read_one(f, images_root) for f in files]
