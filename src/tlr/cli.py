"""The ``tlr`` command. It only parses arguments and calls one typed function per command;
every ``TlrError`` becomes a one-line message on stderr and exit status 2."""

from __future__ import annotations

import argparse
import json
import logging
import sys
from pathlib import Path

from tlr.errors import TlrError


def _size(text: str) -> tuple[int, int]:
    try:
        w, h = text.lower().split("x")
        return int(w), int(h)
    except ValueError:
        raise argparse.ArgumentTypeError(f"expected WIDTHxHEIGHT like 1280x720, got {text!r}") from None


class _Progress:
    """A one-line progress counter on stderr (files only; silent when not a terminal)."""

    def __init__(self, what: str):
        self.what = what
        self.tty = sys.stderr.isatty()

    def __call__(self, done: int, total: int) -> None:
        if self.tty:
            print(f"\r{self.what} {done}/{total}", end="" if done < total else "\n", file=sys.stderr, flush=True)


def cmd_data_stats(args) -> int:
    from tlr.datasets import filter_split, read_dataset
    from tlr.datasets.stats import compute_stats

    samples = filter_split(read_dataset(args.path, args.format, args.images), args.split)
    stats = compute_stats(samples)
    print(stats.table())
    if args.json:
        from tlr.io.files import write_text
        write_text(args.json, json.dumps(stats.__dict__, indent=2))
    return 0


def cmd_data_show(args) -> int:
    from tlr.datasets import filter_split, read_dataset
    from tlr.io.files import read_image, write_image
    from tlr.viz import draw_boxes

    samples = filter_split(read_dataset(args.path, args.format, args.images), args.split)
    if args.only_boxes:
        samples = [s for s in samples if len(s.boxes)]
    samples = samples[: args.limit] if args.limit else samples
    out = Path(args.out)
    progress = _Progress("drawing")
    for i, s in enumerate(samples):
        image = read_image(s.image)
        if image.shape[:2] != (s.height, s.width):
            raise TlrError(f"{s.image}: labels say {s.width}x{s.height}, image is {image.shape[1]}x{image.shape[0]}")
        drawn = draw_boxes(image, s.boxes, s.states, dontcare=s.dontcare)
        write_image(out / (Path(s.image).stem + ".jpg"), drawn)
        progress(i + 1, len(samples))
    print(f"drew {len(samples)} images into {out}")
    return 0


def cmd_data_convert(args) -> int:
    from tlr.datasets import read_dataset, write_dataset

    samples = read_dataset(args.path, args.format, args.images)
    write_dataset(samples, args.out, args.to)
    print(f"wrote {len(samples)} images, {sum(len(s.boxes) for s in samples)} boxes as {args.to} to {args.out}")
    return 0


def cmd_synth(args) -> int:
    from tlr.synth.generator import SynthConfig, write_synth

    w, h = args.size
    cfg = SynthConfig(width=w, height=h, frames=args.frames, fps=args.fps, seed=args.seed, mode=args.mode)
    samples = write_synth(cfg, args.out, video=args.video, backgrounds=args.backgrounds, crops=args.crops,
                          progress=_Progress("rendering"))
    boxes = sum(len(s.boxes) for s in samples)
    print(f"wrote {len(samples)} frames ({w}x{h}), {boxes} light boxes, to {args.out}")
    return 0


def cmd_demo_synth(args) -> int:
    """The embedded default until the pipeline exists: generate a clip and draw its ground truth."""
    from tlr.datasets import read_dataset
    from tlr.datasets.stats import compute_stats
    from tlr.synth.generator import SynthConfig, write_synth

    out = Path(args.out)
    write_synth(SynthConfig(frames=args.frames, seed=args.seed), out, video=True, progress=_Progress("rendering"))
    samples = read_dataset(out / "labels.csv")
    ns = argparse.Namespace(path=str(out / "labels.csv"), format=None, images=None, split=None,
                            only_boxes=False, limit=0, out=str(out / "shown"))
    cmd_data_show(ns)
    print(compute_stats(samples).table())
    print(f"demo written to {out} (video.mp4, frames/, labels.csv, shown/)")
    return 0


def build_parser() -> argparse.ArgumentParser:
    from tlr import __version__
    from tlr.datasets import READ_FORMATS, WRITE_FORMATS

    p = argparse.ArgumentParser(prog="tlr", description="Traffic-light recognition: detection, tracking, state.")
    p.add_argument("--version", action="version", version=f"tlr {__version__}")
    p.add_argument("-v", "--verbose", action="store_true", help="log debug messages")
    sub = p.add_subparsers(dest="command", required=True)

    data = sub.add_parser("data", help="inspect and convert labelled datasets").add_subparsers(dest="data_command", required=True)

    def dataset_args(q):
        q.add_argument("path", help="label file or folder (format recognised automatically)")
        q.add_argument("--format", choices=READ_FORMATS, help="override format detection")
        q.add_argument("--images", help="folder the images are looked up in (BDD100K, Bosch, LISA, VOC)")
        q.add_argument("--split", help="only samples of this split (e.g. train, val)")

    q = data.add_parser("stats", help="images, boxes per state, box heights")
    dataset_args(q)
    q.add_argument("--json", help="also write the statistics as JSON")
    q.set_defaults(func=cmd_data_stats)

    q = data.add_parser("show", help="draw boxes and states onto the images")
    dataset_args(q)
    q.add_argument("--out", required=True, help="output folder")
    q.add_argument("--limit", type=int, default=0, help="draw at most this many images (0: all)")
    q.add_argument("--only-boxes", action="store_true", help="skip images without boxes")
    q.set_defaults(func=cmd_data_show)

    q = data.add_parser("convert", help="convert labels to another format")
    dataset_args(q)
    q.add_argument("--to", required=True, choices=WRITE_FORMATS)
    q.add_argument("--out", required=True, help="output file (csv, coco) or folder (yolo)")
    q.set_defaults(func=cmd_data_convert)

    q = sub.add_parser("synth", help="generate synthetic traffic-light frames with ground truth")
    q.add_argument("--out", required=True, help="output folder (frames/, labels.csv, video.mp4)")
    q.add_argument("--frames", type=int, default=300)
    q.add_argument("--size", type=_size, default=(1280, 720), help="WIDTHxHEIGHT (default 1280x720)")
    q.add_argument("--fps", type=float, default=30.0)
    q.add_argument("--seed", type=int, default=0)
    q.add_argument("--mode", choices=["sequence", "stills"], default="sequence")
    q.add_argument("--video", action="store_true", help="also write video.mp4")
    q.add_argument("--backgrounds", help="folder of background images instead of procedural scenes")
    q.add_argument("--crops", help="folder with red/ yellow/ green/ crops to paste instead of drawn heads")
    q.set_defaults(func=cmd_synth)

    q = sub.add_parser("demo", help="the embedded default: a synthetic clip, processed, into a folder")
    q.add_argument("--out", default="tlr_demo", help="output folder (default ./tlr_demo)")
    q.add_argument("--frames", type=int, default=150)
    q.add_argument("--seed", type=int, default=0)
    q.set_defaults(func=cmd_demo_synth)
    return p


def main(argv: list[str] | None = None) -> int:
    parser = build_parser()
    args = parser.parse_args(argv)
    logging.basicConfig(level=logging.DEBUG if args.verbose else logging.WARNING, format="%(levelname)s %(name)s: %(message)s")
    try:
        return args.func(args)
    except TlrError as e:
        print(f"tlr: error: {e}", file=sys.stderr)
        return 2
    except KeyboardInterrupt:
        print("tlr: interrupted", file=sys.stderr)
        return 130
    except OSError as e:
        print(f"tlr: error: {e.strerror or e}: {e.filename or ''}".rstrip(": "), file=sys.stderr)
        return 2


if __name__ == "__main__":
    sys.exit(main())
