"""The ``tlr`` command. It only parses arguments and calls one typed function per command;
every ``TlrError`` becomes a one-line message on stderr and exit status 2."""

from __future__ import annotations

import os
import signal
import sys


def _interrupted(*_):
    """Ctrl-C before a command has started (imports, parsing): nothing to clean up yet."""
    print("tlr: interrupted", file=sys.stderr, flush=True)
    os._exit(130)


# Run as a program (``python -m tlr.cli`` or the ``tlr`` script): Ctrl-C while the modules below
# load is one line too, not a traceback (on a loaded machine the imports take a while).
if __name__ == "__main__" or os.path.basename(getattr(sys.modules.get("__main__"), "__file__", None) or "") == "tlr":
    signal.signal(signal.SIGINT, _interrupted)

import argparse  # noqa: E402
import json  # noqa: E402
import logging  # noqa: E402
import threading  # noqa: E402
from pathlib import Path  # noqa: E402

# FFmpeg (inside OpenCV) prints its own decoder complaints straight to stderr; the CLI reports
# bad videos itself in one line, so keep FFmpeg quiet unless the user asked otherwise.
os.environ.setdefault("OPENCV_FFMPEG_LOGLEVEL", "-8")

from tlr.errors import TlrError  # noqa: E402


def _size(text: str) -> tuple[int, int]:
    try:
        w, h = text.lower().split("x")
        return int(w), int(h)
    except ValueError:
        raise argparse.ArgumentTypeError(f"expected WIDTHxHEIGHT like 1280x720, got {text!r}") from None


def _whole_number(low: int, high: int | None = None, what: str = "a whole number"):
    """An argparse type: an integer in [low, high], with a one-line error naming the range."""
    span = f">= {low}" if high is None else f"({low}-{high})"

    def parse(text: str) -> int:
        try:
            v = int(text)
        except ValueError:
            raise argparse.ArgumentTypeError(f"expected {what} {span}, got {text!r}") from None
        if v < low or (high is not None and v > high):
            raise argparse.ArgumentTypeError(f"expected {what} {span}, got {v}" if high is not None
                                             else f"must be >= {low}, got {v}")
        return v

    return parse


_positive_int = _whole_number(1)
_non_negative_int = _whole_number(0)
_port = _whole_number(0, 65535, "a port number")


def _positive_float(text: str) -> float:
    v = _number(text)
    if v <= 0:
        raise argparse.ArgumentTypeError(f"must be > 0, got {v:g}")
    return v


def _number(text: str) -> float:
    try:
        v = float(text)
    except ValueError:
        raise argparse.ArgumentTypeError(f"expected a number, got {text!r}") from None
    if v != v or v in (float("inf"), float("-inf")):
        raise argparse.ArgumentTypeError(f"expected a finite number, got {text!r}")
    return v


def _non_negative(text: str) -> float:
    v = _number(text)
    if v < 0:
        raise argparse.ArgumentTypeError(f"must be >= 0, got {v:g}")
    return v


def _unit(text: str) -> float:
    v = _number(text)
    if not 0 <= v <= 1:
        raise argparse.ArgumentTypeError(f"must be between 0 and 1, got {v:g}")
    return v


class _Help(argparse.HelpFormatter):
    """Help that shows an option's default where it has a meaningful one (not None, False or [])."""

    def _get_help_string(self, action):
        text = action.help or ""
        if "%(default)" in text or "(default" in text or action.default in (None, False, [], argparse.SUPPRESS) or not action.option_strings:
            return text
        return f"{text} (default: %(default)s)"


class _Parser(argparse.ArgumentParser):
    """argparse with one-line errors (``tlr: error: ...``, exit 2), as every other error here;
    sub-commands show their defaults in ``--help``."""

    def __init__(self, *args, **kwargs):
        kwargs.setdefault("formatter_class", _Help)
        super().__init__(*args, **kwargs)

    def error(self, message: str):
        self.exit(2, f"tlr: error: {self.prog.removeprefix('tlr ')}: {message} (see {self.prog} --help)\n"
                  if self.prog != "tlr" else f"tlr: error: {message} (see tlr --help)\n")


class _Progress:
    """A one-line progress counter on stderr (files only; silent when not a terminal)."""

    def __init__(self, what: str):
        self.what = what
        self.tty = sys.stderr.isatty()

    def __call__(self, done: int, total: int) -> None:
        if self.tty:
            print(f"\r{self.what} {done}/{total}", end="" if done < total else "\n", file=sys.stderr, flush=True)


def _dataset_args(q) -> None:
    from tlr.datasets import READ_FORMATS

    q.add_argument("path", help="label file or folder (format recognised automatically)")
    q.add_argument("--format", choices=READ_FORMATS, help="override format detection")
    q.add_argument("--images", help="folder the images are looked up in (BDD100K, Bosch, LISA, VOC)")
    q.add_argument("--split", help="only samples of this split (e.g. train, val)")


def _runtime_args(q) -> None:
    from tlr.pipeline.config import BACKENDS

    q.add_argument("--model", metavar="ONNX", help="detector model (default: the shipped one)")
    q.add_argument("--verifier", default="auto", metavar="auto|none|ONNX",
                   help="a second look at each detection (default auto: the shipped verifier with the shipped "
                        "detector, none with another model)")
    q.add_argument("--backend", default="auto", choices=BACKENDS,
                   help="inference runtime (default auto: OpenVINO, bf16 where the CPU has it, else ONNX Runtime)")
    q.add_argument("--threads", type=_positive_int, default=2, help="inference threads (default 2)")


def _pipeline_args(q) -> None:
    from tlr.pipeline.config import BACKENDS

    q.add_argument("--config", metavar="YAML", help="pipeline config (default: the built-in defaults; "
                   "'tlr config --out FILE' writes them, every field commented)")
    q.add_argument("--set", action="append", default=[], metavar="KEY=VALUE",
                   help="override one config field, e.g. --set state.hold_s=2 (repeatable; after --config)")
    q.add_argument("--live", action="store_true", help="live mode: drop frames, always work on the newest")
    q.add_argument("--source-fps", type=_non_negative, metavar="FPS", help="live mode: offer frames at this "
                   "rate (default: the source's; 0: as fast as they decode)")
    q.add_argument("--model", metavar="ONNX", help="detector model (default: the shipped one)")
    q.add_argument("--backend", choices=BACKENDS,
                   help="inference runtime (default auto: OpenVINO, bf16 where the CPU has it, else ONNX Runtime)")
    q.add_argument("--threads", type=_positive_int, help="detector inference threads (default 1: the tracker "
                   "keeps the other core)")
    q.add_argument("--classifier", metavar="ONNX", help="state classifier model (default: the shipped one; "
                   "'none': without)")


def _args_data_stats(q) -> None:
    _dataset_args(q)
    q.add_argument("--json", help="also write the statistics as JSON")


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


def _args_data_show(q) -> None:
    _dataset_args(q)
    q.add_argument("--out", required=True, help="output folder")
    q.add_argument("--limit", type=int, default=0, help="draw at most this many images (0: all)")
    q.add_argument("--only-boxes", action="store_true", help="skip images without boxes")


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


def _args_data_convert(q) -> None:
    from tlr.datasets import WRITE_FORMATS

    _dataset_args(q)
    q.add_argument("--to", required=True, choices=WRITE_FORMATS)
    q.add_argument("--out", required=True, help="output file (csv, coco) or folder (yolo)")


def cmd_data_convert(args) -> int:
    from tlr.datasets import read_dataset, write_dataset

    samples = read_dataset(args.path, args.format, args.images)
    write_dataset(samples, args.out, args.to)
    print(f"wrote {len(samples)} images, {sum(len(s.boxes) for s in samples)} boxes as {args.to} to {args.out}")
    return 0


def _args_synth(q) -> None:
    q.add_argument("--out", required=True, help="output folder (frames/, labels.csv, video.mp4)")
    q.add_argument("--frames", type=int, default=300)
    q.add_argument("--size", type=_size, default=(1280, 720), help="WIDTHxHEIGHT (default 1280x720)")
    q.add_argument("--fps", type=float, default=30.0)
    q.add_argument("--seed", type=int, default=0)
    q.add_argument("--mode", choices=["sequence", "stills"], default="sequence")
    q.add_argument("--video", action="store_true", help="also write video.mp4")
    q.add_argument("--backgrounds", help="folder of background images instead of procedural scenes")
    q.add_argument("--crops", help="folder with red/ yellow/ green/ crops to paste instead of drawn heads")


def cmd_synth(args) -> int:
    from tlr.synth.generator import SynthConfig, write_synth

    w, h = args.size
    cfg = SynthConfig(width=w, height=h, frames=args.frames, fps=args.fps, seed=args.seed, mode=args.mode)
    samples = write_synth(cfg, args.out, video=args.video, backgrounds=args.backgrounds, crops=args.crops,
                          progress=_Progress("rendering"))
    boxes = sum(len(s.boxes) for s in samples)
    print(f"wrote {len(samples)} frames ({w}x{h}), {boxes} light boxes, to {args.out}")
    return 0


def _experiment(args, schema):
    """The experiment YAML as ``schema``, with ``--out`` overriding ``train.out``."""
    import dataclasses

    from tlr.config import load_config

    exp = load_config(args.config, schema)
    if args.out:
        exp = dataclasses.replace(exp, train=dataclasses.replace(exp.train, out=args.out))
    return exp


def _needs_torch(e: ImportError) -> TlrError:
    return TlrError(f"training needs torch: pip install torch==2.13.0 'tlr[train]' ({e.name} is missing)")


def _args_train(q) -> None:
    q.add_argument("--config", required=True, help="experiment YAML (see configs/detector.yaml)")
    q.add_argument("--out", help="override train.out (checkpoints, log)")
    q.add_argument("--resume", action="store_true", help="continue from OUT/last.pt")
    q.add_argument("--max-steps", type=int, help="stop after this many steps (smoke tests)")


def cmd_train(args) -> int:
    from tlr.detector.config import DetectorExperiment

    exp = _experiment(args, DetectorExperiment)
    try:
        from tlr.detector.train import train
    except ImportError as e:
        raise _needs_torch(e) from None
    from tlr.eval.detection import evaluate_detector

    last = train(exp, resume=args.resume, max_steps=args.max_steps, evaluate=evaluate_detector)
    print(f"checkpoint: {last}")
    return 0


def _args_train_classifier(q) -> None:
    q.add_argument("--config", required=True, help="experiment YAML (see configs/classifier.yaml)")
    q.add_argument("--out", help="override train.out (checkpoint, log)")
    q.add_argument("--max-steps", type=int, help="stop after this many steps (smoke tests)")
    q.add_argument("--export", help="also export the ONNX model here, with its card (val accuracy) beside it")


def _train_crop_model(args, schema, module: str) -> int:
    """``tlr train-classifier`` and ``tlr train-verifier``: train, then optionally export with the card."""
    import importlib

    exp = _experiment(args, schema)
    try:
        m = importlib.import_module(module)
    except ImportError as e:
        raise _needs_torch(e) from None
    ck = m.train(exp, max_steps=args.max_steps)
    print(f"checkpoint: {ck}")
    if args.export:
        report = m.export_onnx(ck, args.export)
        print(f"wrote {args.export} (ONNX vs PyTorch max abs diff {report['max_abs_diff']:.2e})")
        card = m.write_card(args.export, exp, args.config, args.out)
        print(f"wrote {card}")
    return 0


def cmd_train_classifier(args) -> int:
    from tlr.classifier.config import ClassifierExperiment

    return _train_crop_model(args, ClassifierExperiment, "tlr.classifier.train")


def _args_train_verifier(q) -> None:
    q.add_argument("--config", required=True, help="experiment YAML (see configs/verifier.yaml)")
    q.add_argument("--out", help="override train.out (checkpoint, log)")
    q.add_argument("--max-steps", type=int, help="stop after this many steps (smoke tests)")
    q.add_argument("--export", help="also export the ONNX model here, with its card (val P/R/F1 with and without it)")
    q.add_argument("--checkpoint", metavar="PT",
                   help="export this trained verifier.pt (needs --export) with the config's run-time settings "
                        "(operating_point, blur, fusion, zoom) instead of training; its training settings must be the config's")


def cmd_train_verifier(args) -> int:
    from tlr.classifier.config import VerifierExperiment

    if not args.checkpoint:
        return _train_crop_model(args, VerifierExperiment, "tlr.classifier.verifier_train")
    if not args.export:
        raise TlrError("--checkpoint exports a trained verifier: give --export OUT.onnx")
    exp = _experiment(args, VerifierExperiment)
    try:
        from tlr.classifier import verifier_train as m
    except ImportError as e:
        raise _needs_torch(e) from None
    report = m.export_onnx(args.checkpoint, args.export, runtime=exp)
    print(f"wrote {args.export} (ONNX vs PyTorch max abs diff {report['max_abs_diff']:.2e})")
    print(f"wrote {m.write_card(args.export, exp, args.config, checkpoint=args.checkpoint)}")
    return 0


def _args_export(q) -> None:
    q.add_argument("checkpoint", help="a training checkpoint (.pt), or an exported .onnx to re-set its "
                   "operating point / pyramid without touching its weights")
    q.add_argument("--out", required=True, help="ONNX file to write")
    q.add_argument("--int8", help="also write a statically quantised INT8 model here")
    q.add_argument("--input-size", type=_size, help="WIDTHxHEIGHT network input (default: the trained one)")
    q.add_argument("--score-threshold", type=_unit, help="operating point stored in the model (default: the config's)")
    q.add_argument("--pyramid", type=float, nargs="*", metavar="SCALE",
                   help="run-time pyramid scales stored in the model, e.g. 0.375 (default: the config's)")
    q.add_argument("--calibration", nargs="+", default=["../shared/data/dtld/labels.csv"],
                   help="label files whose train images calibrate INT8")
    q.add_argument("--calibration-images", type=int, default=64)


def cmd_export(args) -> int:
    try:
        from tlr.detector.export import export_onnx, quantize_int8
    except ImportError as e:
        raise TlrError(f"export needs torch and onnx: pip install torch==2.13.0 'tlr[train]' ({e.name} is missing)") from None
    if Path(args.checkpoint).suffix == ".onnx":   # an exported model: new run-time options, same weights
        from tlr.detector.export import set_run_time_options

        if args.int8 or args.input_size:
            raise TlrError("an .onnx input takes only --score-threshold and --pyramid (export its checkpoint for the rest)")
        detect = set_run_time_options(args.checkpoint, args.out, score_threshold=args.score_threshold,
                                      pyramid=args.pyramid)
        print(f"wrote {args.out} (weights of {args.checkpoint}; score >= {detect.get('score_threshold')}, "
              f"pyramid {detect.get('pyramid', [])})")
        return 0
    report = export_onnx(args.checkpoint, args.out, input_size=args.input_size, score_threshold=args.score_threshold,
                         pyramid=args.pyramid)
    print(f"wrote {args.out} (ONNX vs PyTorch max abs diff {report['max_abs_diff']:.2e})")
    if args.int8:
        from tlr.datasets import filter_split, read_dataset
        images = []
        for path in args.calibration:
            images += [s.image for s in filter_split(read_dataset(path), "train")]
        quantize_int8(args.out, args.int8, images, limit=args.calibration_images)
        print(f"wrote {args.int8} (INT8, calibrated on {min(len(images), args.calibration_images)} training images)")
    return 0


def _args_average(q) -> None:
    q.add_argument("checkpoints", nargs="+", help="two or more checkpoints of one architecture, or two or more "
                   "exported models (.onnx: the mean of their folded weights, written as a model)")
    q.add_argument("--out", required=True, help="checkpoint to write (export it with tlr export); .onnx for models")
    q.add_argument("--weights", type=float, nargs="+", help="one weight per checkpoint (default: equal); with a "
                   "run's init.pt: WiSE-FT")


def cmd_average(args) -> int:
    how = "weighted mean" if args.weights else "mean"
    onnx_in = [str(p).endswith(".onnx") for p in args.checkpoints]
    if any(onnx_in):
        if not all(onnx_in) or not str(args.out).endswith(".onnx"):
            raise TlrError("tlr average: either checkpoints (.pt) to a checkpoint, or models (.onnx) to a .onnx model")
        for p in args.checkpoints:
            if not Path(p).is_file():
                raise TlrError(f"model not found: {p}")
        from tlr.detector.average import average_exported
        average_exported(args.checkpoints, args.out, args.weights)
        print(f"wrote {args.out} ({how} of the folded weights of {len(args.checkpoints)} models)")
        return 0
    try:
        from tlr.detector.average import average_checkpoints
    except ImportError as e:
        raise TlrError(f"average needs torch: pip install torch==2.13.0 'tlr[train]' ({e.name} is missing)") from None
    average_checkpoints(args.checkpoints, args.out, args.weights)
    print(f"wrote {args.out} ({how} of the EMA weights of {len(args.checkpoints)} checkpoints)")
    return 0


def _images_of(path: Path) -> list[Path]:
    from tlr.io.files import IMAGE_SUFFIXES, list_images
    if path.is_dir():
        images = list_images(path)
        if not images:
            raise TlrError(f"no images in folder {path}")
        return images
    if not path.exists():
        raise TlrError(f"input not found: {path}")
    if path.suffix.lower() not in IMAGE_SUFFIXES:
        raise TlrError(f"{path}: not an image (expected {', '.join(IMAGE_SUFFIXES)}) or a folder of images")
    return [path]


def _args_detect(q) -> None:
    q.add_argument("input", help="an image file or a folder of images")
    q.add_argument("--out", required=True, help="output folder: detections.json and one drawn image per input")
    q.add_argument("--score", type=_unit, help="score threshold (default: the model's operating point)")
    _runtime_args(q)


def cmd_detect(args) -> int:
    from tlr.detector.runtime import DetectorRuntime
    from tlr.io.files import read_image, staged_folder, write_image, write_text
    from tlr.viz import draw_boxes

    images = _images_of(Path(args.input))
    det = DetectorRuntime(args.model, backend=args.backend, threads=args.threads, score_threshold=args.score,
                          verifier=args.verifier)
    out = Path(args.out)
    records = []
    progress = _Progress("detecting")
    with staged_folder(out) as tmp:   # all or nothing: a corrupt image leaves no drawn images behind
        for i, path in enumerate(images):
            frame = read_image(path)
            dets = det(frame)
            labels = [f"{det.class_names[s]} {c:.2f}" for s, c in zip(dets.state, dets.score)]
            write_image(tmp / (path.stem + ".jpg"), draw_boxes(frame, dets.xyxy, dets.state, labels=labels))
            records.append({"image": str(path), "detections": [
                {"box": [round(float(v), 1) for v in b], "score": round(float(c), 4), "state": det.class_names[s]}
                for b, c, s in zip(dets.xyxy, dets.score, dets.state)]})
            progress(i + 1, len(images))
        write_text(tmp / "detections.json", json.dumps(records, indent=1))
    n = sum(len(r["detections"]) for r in records)
    print(f"{n} lights in {len(images)} images ({det.backend}); drawn into {out}")
    return 0


def _args_mine(q) -> None:
    q.add_argument("--labels", nargs="+", required=True, help="label files (any readable format)")
    q.add_argument("--split", help="only this split (e.g. train)")
    q.add_argument("--score", type=_unit, default=0.3, help="keep unmatched detections at this score or more (default 0.3)")
    q.add_argument("--out", required=True, help="the JSON file to write (for the training config's data.mined)")
    _runtime_args(q)


def cmd_mine(args) -> int:
    from tlr.datasets import filter_split, read_dataset
    from tlr.detector.negatives import mine
    from tlr.detector.runtime import DetectorRuntime
    from tlr.io.files import write_text

    samples = []
    for path in args.labels:
        samples += filter_split(read_dataset(path), args.split)
    if not samples:
        raise TlrError("no images in " + ", ".join(args.labels) + (f" with split {args.split!r}" if args.split else ""))
    # every box, as the shipped detectors' hard negatives were mined (one_box came later)
    det = DetectorRuntime(args.model, backend=args.backend, threads=args.threads, verifier=args.verifier, one_box=1.5)
    result = mine(lambda f: det(f, score_threshold=args.score), samples, min_score=args.score,
                  progress=_Progress("mining"))
    result.update({"model": str(det.path), "labels": list(args.labels), "split": args.split})
    write_text(args.out, json.dumps(result, indent=1))
    print(f"{result['unmatched']} unmatched detections at score >= {args.score} in {len(result['images'])} of "
          f"{len(samples)} images; wrote {args.out}")
    return 0


def _args_eval_detection(q) -> None:
    q.add_argument("--labels", required=True, help="label file (any readable format); images resolve relative to it")
    q.add_argument("--more-labels", nargs="*", help="further label files scored together with --labels")
    q.add_argument("--split", help="only this split (e.g. val)")
    q.add_argument("--score", type=_unit, help="operating threshold (default: the model's)")
    q.add_argument("--json", help="write the metrics here")
    _runtime_args(q)


def cmd_eval_detection(args) -> int:
    from tlr.datasets import filter_split, read_dataset
    from tlr.detector.runtime import DetectorRuntime
    from tlr.eval.detection import evaluate_detector, format_table
    from tlr.io.files import write_text

    samples = filter_split(read_dataset(args.labels), args.split)
    for extra in args.more_labels or []:
        samples += filter_split(read_dataset(extra), args.split)
    if not samples:
        raise TlrError(f"no images in {args.labels}" + (f" with split {args.split!r}" if args.split else ""))
    det = DetectorRuntime(args.model, backend=args.backend, threads=args.threads, verifier=args.verifier)
    threshold = det.score_threshold if args.score is None else args.score
    result = evaluate_detector(lambda f: det(f, score_threshold=0.01), samples, score_threshold=threshold,
                               progress=_Progress("evaluating"))
    result.update({"model": str(det.path), "backend": det.backend, "labels": [args.labels] + list(args.more_labels or []),
                   "split": args.split})
    print(format_table(result))
    if args.json:
        write_text(args.json, json.dumps(result, indent=2))
    return 0


def _args_eval_classifier(q) -> None:
    from tlr.pipeline.config import BACKENDS

    which = q.add_mutually_exclusive_group(required=True)
    which.add_argument("--labels", help="label file (any readable format)")
    which.add_argument("--crops", help="folder of single-light crops in red/ yellow/ green/ [off/]")
    q.add_argument("--split", help="only this split (e.g. val)")
    q.add_argument("--model", help="classifier ONNX (default: the shipped one)")
    q.add_argument("--backend", default="auto", choices=BACKENDS, help="inference runtime (default auto)")
    q.add_argument("--threads", type=int, default=1)
    q.add_argument("--json", help="write the metrics here")
    q.add_argument("--errors", help="write the misread lights' crops as one image here (PNG or JPEG)")
    q.add_argument("--max-errors", type=int, default=120, help="at most this many crops in --errors")


def cmd_eval_classifier(args) -> int:
    from tlr.classifier.evaluate import evaluate, evaluate_crops, format_result
    from tlr.classifier.runtime import StateClassifier
    from tlr.datasets import filter_split, read_dataset
    from tlr.io.files import write_text

    if args.labels:
        samples = filter_split(read_dataset(args.labels), args.split)
        if not samples:
            raise TlrError(f"no images in {args.labels}" + (f" with split {args.split!r}" if args.split else ""))
    clf = StateClassifier(args.model, backend=args.backend, threads=args.threads)
    errors = [] if args.errors else None
    if args.labels:
        result = evaluate(clf, samples, progress=_Progress("classifying"), errors=errors)
    else:
        result = evaluate_crops(clf, args.crops, progress=_Progress("classifying"), errors=errors)
    result.update({"model": str(clf.path), "backend": clf.backend, "labels": args.labels, "crops": args.crops,
                   "split": args.split})
    print(format_result(result))
    if args.json:
        write_text(args.json, json.dumps(result, indent=2))
    if args.errors:
        from tlr.io.files import write_image
        from tlr.viz import crop_mosaic

        write_image(args.errors, crop_mosaic(errors[:args.max_errors]))
        print(f"wrote {args.errors}: {min(len(errors), args.max_errors)} of {len(errors)} misread lights (true>predicted)")
    return 0


def _args_eval_tracking(q) -> None:
    q.add_argument("--labels", required=True)
    q.add_argument("--frames", help="folder of the frames in name order (default: the labelled images' folder)")
    q.add_argument("--split")
    q.add_argument("--tracker", default="icft", choices=["icft", "csrt", "kcf", "mosse"])
    q.add_argument("--channels", default="hsv+lbp", help="ICFT feature channels: '+'-joined hsv, lbp, hog")
    q.add_argument("--precision-px", type=float, default=5.0, help="centre-error threshold for precision")
    q.add_argument("--min-length", type=int, default=3, help="shortest light sequence scored (frames)")
    q.add_argument("--min-height", type=float, default=0.0, help="skip lights whose first box is shorter (px)")
    q.add_argument("--seed", type=int, default=0)
    q.add_argument("--json", help="write metrics here, and success/precision plots beside it")


def cmd_eval_tracking(args) -> int:
    from tlr.datasets import filter_split, read_dataset
    from tlr.eval.tracking import evaluate_tracking, save_plots
    from tlr.io.files import write_text
    from tlr.tracking.features import parse_channels

    try:
        channels = parse_channels(args.channels)
    except ValueError as e:
        raise TlrError(str(e)) from None
    samples = filter_split(read_dataset(args.labels), args.split)
    r = evaluate_tracking(samples, tracker=args.tracker, channels=channels,
                          frames_dir=Path(args.frames) if args.frames else None,
                          precision_px=args.precision_px, seed=args.seed, min_length=args.min_length,
                          min_height=args.min_height)
    name = args.tracker if args.tracker != "icft" else f"icft {r['channels']}"
    print(f"{name}: {r['sequences']} light sequences, {r['frames']} frames")
    print(f"mean IoU {r['mean_iou']:.3f}  AUC {r['auc']:.3f}  centre error {r['centre_error']:.2f} px  "
          f"precision@{args.precision_px:g}px {r['precision']:.3f}  {r['fps']:.0f} frames/s")
    if args.json:
        write_text(args.json, json.dumps(r, indent=2))
        save_plots({name: r}, Path(args.json).with_suffix(""))
    return 0


def _pipeline_config(args):
    import dataclasses

    from tlr.config import load_config
    from tlr.pipeline.config import PipelineConfig

    cfg = load_config(getattr(args, "config", None), PipelineConfig, getattr(args, "set", None) or ())
    d = cfg.detector
    if getattr(args, "model", None):
        d = dataclasses.replace(d, model=args.model)
    if getattr(args, "backend", None):
        d = dataclasses.replace(d, backend=args.backend)
    if getattr(args, "threads", None):
        d = dataclasses.replace(d, threads=args.threads)
    c = cfg.classifier
    if getattr(args, "classifier", None):
        c = (dataclasses.replace(c, enabled=False) if args.classifier == "none"
             else dataclasses.replace(c, enabled=True, model=args.classifier))
    return dataclasses.replace(cfg, detector=d, classifier=c)


def _print_run(r: dict) -> None:
    ms = r["thread_ms_per_item"]
    print(f"{r['frames_processed']} frames processed ({r['mode']}, {r['frames_dropped']} dropped) in {r['wall_s']:.1f} s: "
          f"{r['fps']:.1f} FPS; {r['tracks']} tracks, {r['flashing_tracks']} flashing")
    clf = f", state classifier {r['classifier_backend']}" if r.get("classifier_backend") else ", no state classifier"
    print(f"time per item: reading {ms['reading']:.1f} ms, detection {ms['detection']:.1f} ms "
          f"({r['detections_run']} runs, {r['detector_backend']}), tracking {ms['tracking']:.1f} ms{clf}")
    if r["light_frames_by_state"]:
        print("light-frames by state: " + ", ".join(f"{k} {v}" for k, v in sorted(r["light_frames_by_state"].items())))
    if r.get("truncated"):
        what = "recording's file ends early" if r.get("recording") else "video ended before its declared frame count"
        print(f"warning: the {what} (truncated or corrupt); outputs cover the {r['frames_read']} frames that decoded")


def _args_run(q) -> None:
    q.add_argument("input", help="video file, folder of frames, drive recording (ROS 1 .bag, ROS 2 bag folder, "
                   ".mcap), camera index (0) or stream URL")
    q.add_argument("--out", required=True, help="output folder")
    q.add_argument("--topic", help="a recording's image topic (default: its only one)")
    q.add_argument("--no-video", action="store_true", help="skip the annotated video")
    q.add_argument("--mcap", action=argparse.BooleanOptionalAction, default=None,
                   help="write lights.mcap for Foxglove (images, annotations, Autoware traffic lights; "
                   "default: on for a recording)")
    q.add_argument("--ros2-bag", action="store_true", help="also write the ROS topics as a ROS 2 bag in OUT/ros2 "
                   "(for ros2 bag play)")
    q.add_argument("--foxglove", nargs="?", type=_port, const=8765, metavar="PORT",
                   help="serve the results live to Foxglove on ws://127.0.0.1:PORT (default port 8765; 0: any free)")
    _pipeline_args(q)


def cmd_run(args) -> int:
    from tlr.pipeline.run import run_pipeline

    def serving(port: int) -> None:
        print(f"Foxglove live view: ws://127.0.0.1:{port} (Foxglove: Open connection, Foxglove WebSocket)",
              file=sys.stderr, flush=True)

    cfg = _pipeline_config(args)
    r = run_pipeline(args.input, args.out, cfg, live=args.live, video=not args.no_video,
                     source_fps=args.source_fps, progress=_Progress("frames"), topic=args.topic, mcap=args.mcap,
                     foxglove_port=args.foxglove, ros2_bag=args.ros2_bag, serving=serving)
    _print_run(r)
    print("wrote " + ", ".join(r["files"]))
    return 0


def _args_batch(q) -> None:
    q.add_argument("inputs", nargs="+", help="recordings: files, folders, glob patterns, or .txt lists of them")
    q.add_argument("--out", required=True, help="output folder: OUT/<name>/ per recording, OUT/summary.json and .csv")
    q.add_argument("--ray", metavar="auto|ADDRESS|off", help="run on Ray: auto starts a local one, an address joins a "
                   "cluster (default: auto when Ray is installed and there are several recordings, else off)")
    q.add_argument("--cpus-per-task", type=_positive_float, default=1.0, help="Ray CPUs per recording (default 1)")
    q.add_argument("--retries", type=_non_negative_int, default=3, help="Ray retries of a task whose worker died (default 3)")
    q.add_argument("--dashboard", action="store_true", help="with --ray auto: start Ray's dashboard")
    q.add_argument("--find", action="append", default=[], choices=("flashing", "red-approach", "state-change"),
                   help="scene mining: OUT/events.csv and a contact sheet per event (repeatable)")
    q.add_argument("--shard-minutes", type=_non_negative, default=0.0, metavar="MIN",
                   help="split recordings longer than this into shards of this length, one task each, tracks "
                   "stitched across their overlap (default 0: never; a sharded recording gets no video or MCAP)")
    q.add_argument("--shard-overlap-s", type=_positive_float, default=5.0, metavar="S",
                   help="seconds each shard runs into the next (default 5)")
    q.add_argument("--topic", help="the recordings' image topic (default: each one's only one)")
    q.add_argument("--no-video", action="store_true", help="skip each annotated video (and the contact sheets)")
    q.add_argument("--mcap", action=argparse.BooleanOptionalAction, default=None,
                   help="write lights.mcap (default: for recordings)")
    _pipeline_args(q)


def cmd_batch(args) -> int:
    from tlr.batch import BatchOptions, run_batch
    from tlr.config import to_dict

    cfg = _pipeline_config(args)
    ray = args.ray
    if ray is None:
        import importlib.util

        from tlr.batch import expand_inputs

        ray = "auto" if importlib.util.find_spec("ray") is not None and len(expand_inputs(args.inputs)) > 1 else None
    elif ray == "off":
        ray = None
    options = BatchOptions(config=to_dict(cfg), live=args.live, video=not args.no_video, mcap=args.mcap,
                           topic=args.topic, find=tuple(dict.fromkeys(args.find)), shard_s=60 * args.shard_minutes,
                           overlap_s=args.shard_overlap_s)
    from tqdm import tqdm

    bar = tqdm(unit=" frames", disable=not sys.stderr.isatty(), desc="recordings 0/?")

    def progress(done: int, total: int, frames: int) -> None:
        bar.set_description(f"recordings {done}/{total}", refresh=False)
        bar.update(frames - bar.n)

    try:
        summary = run_batch(args.inputs, args.out, options, ray_address=ray, num_cpus=args.cpus_per_task,
                            max_retries=args.retries, dashboard=args.dashboard, progress=progress)
    finally:
        bar.close()
    t = summary["totals"]
    print(f"{t['recordings']} recordings ({summary['engine']}): {t['done']} done, {t['skipped']} skipped (complete "
          f"already), {t['failed']} failed; {t['frames']} frames, {t['tracks']} tracks, {t['flashing_tracks']} flashing")
    for r in summary["recordings"]:
        if r["status"] == "failed":
            print(f"failed: {r['input']}: {r['error']}")
    if "events" in summary:
        print(f"{summary['events']} events in {Path(args.out) / 'events.csv'}")
    print(f"wrote {Path(args.out) / 'summary.json'}, {Path(args.out) / 'summary.csv'}")
    return 1 if t["failed"] else 0


def _args_report(q) -> None:
    q.add_argument("--out", required=True, help="folder for report.html (self-contained) and report.md")
    q.add_argument("--results", default="benchmarks/results", help="the benchmarks' results files (default: "
                   "benchmarks/results of this checkout)")
    q.add_argument("--model", help="the detector the results are of, for its hash and the annotated frames "
                   "(default: the shipped one)")
    q.add_argument("--frames", nargs="+", metavar="LABELS[:SPLIT]",
                   help="label files whose images give the strips of annotated frames (default: "
                   + ", ".join(DEFAULT_FRAMES) + " where they exist)")
    q.add_argument("--no-frames", action="store_true", help="no annotated frames")
    q.add_argument("--rerun", nargs="?", type=float, const=30.0, default=0.0, metavar="MINUTES",
                   help="first re-run the benchmarks behind the page (a source checkout), cheapest first, each only "
                   "while its measured cost fits in MINUTES (default 30)")


#: the annotated frames' default sources: in-domain val and the never-seen set, beside the checkout
DEFAULT_FRAMES = ("../shared/data/dtld/labels.csv:val", "../shared/data/indonesia/labels.csv")


def cmd_report(args) -> int:
    from tlr.detector.runtime import DEFAULT_MODEL
    from tlr.report import build_report

    if args.rerun < 0:
        raise TlrError(f"--rerun: minutes must be positive, got {args.rerun:g}")
    if args.no_frames:
        frames = []
    elif args.frames:
        frames = args.frames
    else:
        frames = [f for f in DEFAULT_FRAMES if Path(f.rsplit(":", 1)[0]).is_file()]
    log = lambda msg: print(msg, file=sys.stderr, flush=True)
    for path in build_report(args.out, args.results, args.model or DEFAULT_MODEL, frames=frames,
                             rerun_minutes=args.rerun, log=log):
        print(f"wrote {path}")
    return 0


def _args_inspect(q) -> None:
    q.add_argument("recording", help="ROS 1 .bag, ROS 2 bag folder or .mcap file")
    q.add_argument("--json", action="store_true", help="print JSON instead of a table")


def cmd_inspect(args) -> int:
    import json

    from tlr.io.recording import inspect_recording

    info = inspect_recording(args.recording)
    if args.json:
        print(json.dumps(info, indent=2))
        return 0
    print(f"{info['input']}: {info['messages']} messages, {info['duration_s']:.1f} s")
    rows = [("topic", "type", "messages", "image", "rate")]
    for t in info["topics"]:
        size = "x".join(map(str, t["image_size"])) if "image_size" in t else ""
        rows.append((t["topic"], t["type"], str(t["count"]), size, f"{t['rate_hz']:.1f} Hz" if "rate_hz" in t else ""))
    widths = [max(len(r[k]) for r in rows) for k in range(5)]
    for r in rows:
        print("  ".join(c.ljust(w) for c, w in zip(r, widths)).rstrip())
    return 0


def _args_config(q) -> None:
    q.add_argument("--out", help="file to write (default: print it)")


def cmd_config(args) -> int:
    from tlr.io.files import write_text
    from tlr.pipeline.config import DEFAULT_CONFIG_FILE

    text = DEFAULT_CONFIG_FILE.read_text(encoding="utf-8")
    if args.out:
        write_text(args.out, text)
        print(f"wrote {args.out}")
    else:
        print(text, end="")
    return 0


def _args_demo(q) -> None:
    q.add_argument("--out", default="tlr_demo", help="output folder (default ./tlr_demo)")
    q.add_argument("--frames", type=int, default=150)
    q.add_argument("--seed", type=int, default=0)


def cmd_demo(args) -> int:
    """The embedded default: a synthetic clip with the generator, the pipeline on it, outputs."""
    from tlr.pipeline.config import PipelineConfig
    from tlr.pipeline.run import run_pipeline
    from tlr.synth.generator import SynthConfig, write_synth

    out = Path(args.out)
    write_synth(SynthConfig(frames=args.frames, seed=args.seed, flashing_prob=0.3), out / "input", video=True,
                progress=_Progress("rendering"))
    r = run_pipeline(str(out / "input" / "video.mp4"), out, PipelineConfig(), progress=_Progress("frames"))
    _print_run(r)
    print(f"demo written to {out}: annotated.mp4, lights.jsonl, tracks.mot.txt, summary.json (input clip in {out / 'input'})")
    return 0


def _args_eval_pipeline(q) -> None:
    q.add_argument("--labels", required=True, help="label file listing the frames to score")
    q.add_argument("--more-labels", nargs="*", help="further sequences (for --compare)")
    q.add_argument("--frames", help="folder of all frames in name order (default: the labelled images' folder)")
    q.add_argument("--detector-only", action="store_true", help="the baseline: detect every frame, no tracking")
    q.add_argument("--compare", action="store_true", help="pipeline vs detector-only on every sequence, with t-tests")
    q.add_argument("--json", help="write metrics here (and a per-thread timing plot beside it)")
    _pipeline_args(q)


def cmd_eval_pipeline(args) -> int:
    from tlr.datasets import read_dataset
    from tlr.eval.pipeline import evaluate_pipeline, save_thread_plot, t_test
    from tlr.io.files import write_text
    from tlr.pipeline.run import make_detector

    cfg = _pipeline_config(args)
    det = make_detector(cfg)
    labels = [args.labels] + list(args.more_labels or [])
    if args.frames and len(labels) > 1:
        raise TlrError("--frames names one folder; with several label files each uses its images' folder")

    def one(path: str, detector_only: bool) -> dict:
        samples = read_dataset(path)
        if not samples:
            raise TlrError(f"{path}: no labelled frames")
        frames = Path(args.frames) if args.frames else samples[0].image.parent
        r = evaluate_pipeline(samples, frames, cfg, det, live=args.live, detector_only=detector_only,
                              source_fps=args.source_fps)
        r["labels"] = path
        return r

    def show(name: str, r: dict) -> None:
        print(f"{name:>14}: frames {r['frames']} ({r['scored_frames']} scored)  time {r['processing_time_s']:.1f} s  "
              f"FPS {r['fps']:.1f}  P {r['precision']:.3f}  R {r['recall']:.3f}  F1 {r['f1']:.3f}  "
              f"state acc {r['state_accuracy']:.3f}")

    if args.compare:
        runs = {"pipeline": [one(p, False) for p in labels], "detector-only": [one(p, True) for p in labels]}
        for name, rs in runs.items():
            for r in rs:
                show(name, r)
        base = runs["detector-only"]
        tests = {}
        for key in ("fps", "precision", "recall"):
            mu0 = sum(r[key] for r in base) / len(base)
            tests[key] = t_test([r[key] for r in runs["pipeline"]], mu0)
            t = tests[key]
            print(f"t-test {key}: pipeline mean {t['mean']:.3f} vs detector-only {mu0:.3f}: T = {t['T']:.3f}, "
                  f"t_0.95({t['n'] - 1}) = {t['critical']:.3f} -> {'reject' if t['reject_h0'] else 'keep'} H0")
        result = {"runs": runs, "t_tests": tests}
        plot_runs = {"pipeline": runs["pipeline"][0], "detector-only": base[0]}
    else:
        r = one(args.labels, args.detector_only)
        show("detector-only" if args.detector_only else "pipeline", r)
        conf = r["state_confusion"]
        print("state confusion (rows true, columns predicted " + "/".join(conf["cols_predicted"]) + "):")
        for name, row in zip(conf["rows_true"], conf["counts"]):
            print(f"  {name:<7} " + " ".join(f"{v:6d}" for v in row))
        result = r
        plot_runs = {r["mode"]: r}
    if args.json:
        write_text(args.json, json.dumps(result, indent=2))
        save_thread_plot(plot_runs, Path(args.json).with_name(Path(args.json).stem + "_threads.png"))
    return 0


#: every command: (parser group, name, help, its arguments, its function), in the order --help lists them
COMMANDS = [
    ("data", "stats", "images, boxes per state, box heights", _args_data_stats, cmd_data_stats),
    ("data", "show", "draw boxes and states onto the images", _args_data_show, cmd_data_show),
    ("data", "convert", "convert labels to another format", _args_data_convert, cmd_data_convert),
    ("sub", "synth", "generate synthetic traffic-light frames with ground truth", _args_synth, cmd_synth),
    ("sub", "train", "train the detector (needs the [train] extra)", _args_train, cmd_train),
    ("sub", "train-classifier", "train the state classifier on light crops (needs the [train] extra)", _args_train_classifier, cmd_train_classifier),
    ("sub", "train-verifier", "train the light verifier, a second look at each detection (needs the [train] extra)",
     _args_train_verifier, cmd_train_verifier),
    ("sub", "export", "checkpoint -> ONNX with metadata (needs the [train] extra)", _args_export, cmd_export),
    ("sub", "average", "mean of the weights of checkpoints fine-tuned from one start (needs the [train] extra)", _args_average, cmd_average),
    ("sub", "detect", "detect lights in an image or a folder of images", _args_detect, cmd_detect),
    ("sub", "mine", "the detector's confident detections that match no label, for training (data.mined: hard "
     "negatives, or unlabelled lights as don't-care)", _args_mine, cmd_mine),
    ("ev", "detection", "precision/recall/F1/AP of the detector on labelled images", _args_eval_detection, cmd_eval_detection),
    ("ev", "classifier", "accuracy of the state classifier on labelled boxes or a folder of crops", _args_eval_classifier, cmd_eval_classifier),
    ("ev", "tracking", "single-target tracking protocol (paper 3.3)", _args_eval_tracking, cmd_eval_tracking),
    ("sub", "run", "recognise traffic lights in a video, folder of frames, drive recording, camera or stream",
     _args_run, cmd_run),
    ("sub", "batch", "many recordings into one folder with one summary, on Ray or one after the other",
     _args_batch, cmd_batch),
    ("sub", "report", "one HTML page and its Markdown twin from the benchmarks' results: tables beside the paper's, "
     "figures", _args_report, cmd_report),
    ("sub", "inspect", "list a drive recording's topics, types, message counts, duration and image sizes",
     _args_inspect, cmd_inspect),
    ("ev", "pipeline", "whole-system precision/recall/FPS/state accuracy (paper Table 6)", _args_eval_pipeline, cmd_eval_pipeline),
    ("sub", "config", "write the default pipeline config, every field commented", _args_config, cmd_config),
    ("sub", "demo", "the embedded default: a synthetic clip through the whole pipeline", _args_demo, cmd_demo),
]


def build_parser() -> argparse.ArgumentParser:
    """The parser: one line per command (name, help, its arguments, its function); each command's
    arguments are defined beside the function that runs it."""
    from tlr import __version__

    p = _Parser(prog="tlr", description="Traffic-light recognition: detection, tracking, state.")
    p.add_argument("--version", action="version", version=f"tlr {__version__}")
    p.add_argument("-v", "--verbose", action="store_true", help="log debug messages")
    sub = p.add_subparsers(dest="command", required=True)
    data = sub.add_parser("data", help="inspect and convert labelled datasets").add_subparsers(dest="data_command", required=True)
    ev = None
    groups = {"sub": sub, "data": data}
    for parent, name, text, arguments, func in COMMANDS:
        if parent == "ev" and ev is None:   # "eval" is listed where its first sub-command is
            ev = groups["ev"] = sub.add_parser("eval", help="evaluate detection, tracking or the pipeline").add_subparsers(
                dest="eval_command", required=True)
        q = groups[parent].add_parser(name, help=text)
        arguments(q)
        q.set_defaults(func=func)
    return p

def main(argv: list[str] | None = None) -> int:
    on_main_thread = threading.current_thread() is threading.main_thread()
    if on_main_thread:
        previous = signal.signal(signal.SIGINT, _interrupted)
    try:
        parser = build_parser()
        args = parser.parse_args(argv)
    finally:   # from here Ctrl-C is a KeyboardInterrupt again, so the command's own clean-up runs
        if on_main_thread:
            keep = previous is not None and previous not in (_interrupted, signal.default_int_handler)
            signal.signal(signal.SIGINT, previous if keep else _command_interrupted)
    logging.basicConfig(level=logging.DEBUG if args.verbose else logging.WARNING, format="%(levelname)s %(name)s: %(message)s")
    try:
        return args.func(args)
    except TlrError as e:
        print(f"tlr: error: {e}", file=sys.stderr)
        return 2
    except KeyboardInterrupt:
        _leave_interrupted()
    except OSError as e:
        if _SIGINT[0]:
            _leave_interrupted()
        print(f"tlr: error: {e.strerror or e}: {e.filename or ''}".rstrip(": "), file=sys.stderr)
        return 2
    except Exception:
        # Ctrl-C inside a native module's import comes out as another error (pybind11 turns it
        # into "ImportError: initialization failed"): still an interruption, not a crash
        if _SIGINT[0]:
            _leave_interrupted()
        raise


_SIGINT = [False]   # whether Ctrl-C came while a command ran


def _command_interrupted(signum, frame):
    _SIGINT[0] = True
    raise KeyboardInterrupt


def _leave_interrupted():
    """Ctrl-C: outputs were discarded on the way up (staged folders, Outputs.discard). Leave at
    once, without the interpreter's teardown: a native runtime (OpenVINO) still compiling on its
    own threads would abort it ("terminate called...", exit 134)."""
    print("tlr: interrupted", file=sys.stderr)
    sys.stdout.flush()
    sys.stderr.flush()
    logging.shutdown()
    os._exit(130)


if __name__ == "__main__":
    sys.exit(main())
