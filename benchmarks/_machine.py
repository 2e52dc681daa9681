"""A description of the machine a benchmark ran on, for its results file; the synthetic drives
the pipeline benchmarks share; the options that run a pipeline benchmark on a candidate model."""

import argparse
import dataclasses
import subprocess
from pathlib import Path

from tlr.machine import describe  # noqa: F401  (the benchmarks' results files name their machine)


def pipeline_drive(seed: int, frames: int = 300) -> Path:
    """The folder of the synthetic 1280x720 drive the pipeline benchmarks share (written on first
    use into benchmarks/.cache): ``labels.csv`` and ``frames/``."""
    from tlr.synth.generator import SynthConfig, write_synth

    folder = Path(__file__).resolve().parent / ".cache" / f"pipe_synth_{seed}_{frames}"
    if not (folder / "labels.csv").exists():
        write_synth(SynthConfig(frames=frames, seed=seed, flashing_prob=0.2), folder)
    return folder


def run_logged(cmd: list[str], log: Path, cwd: Path) -> None:
    """Run ``cmd`` with its output appended to ``log``; exit naming the log if it fails."""
    with open(log, "a") as f:
        f.write(f"$ {' '.join(cmd)}\n")
        f.flush()
        r = subprocess.run(cmd, stdout=f, stderr=subprocess.STDOUT, cwd=cwd)
    if r.returncode:
        raise SystemExit(f"failed ({r.returncode}): {' '.join(cmd)}; see {log}")


def add_candidate_args(ap: argparse.ArgumentParser) -> None:
    """``--model``, ``--verifier``, ``--set`` and ``--name``: a pipeline benchmark on a candidate
    detector (and verifier) instead of the shipped ones, or with pipeline settings other than the
    defaults, written to its own results files."""
    ap.add_argument("--model", default=None, help="detector ONNX (default: the shipped one)")
    ap.add_argument("--verifier", default="auto", help="auto (the shipped verifier with the shipped detector) | none | ONNX")
    ap.add_argument("--set", action="append", default=[], metavar="KEY=VALUE",
                    help="a pipeline setting other than the default, as `tlr run --set` (repeatable)")
    ap.add_argument("--name", default="", help="results file suffix")


def candidate_config(args: argparse.Namespace):
    """The pipeline defaults with ``add_candidate_args``' ``--set`` settings."""
    from tlr.config import load_config
    from tlr.pipeline.config import PipelineConfig

    return load_config(None, PipelineConfig, args.set)


def candidate_detector(cfg, args: argparse.Namespace):
    """The detector of ``cfg`` with ``add_candidate_args``' model and verifier."""
    from tlr.pipeline.run import make_detector

    return make_detector(dataclasses.replace(cfg, detector=dataclasses.replace(
        cfg.detector, model=args.model, verifier=args.verifier)))


def results_suffix(args: argparse.Namespace) -> str:
    """``_NAME`` for ``--name NAME``, else nothing: the results files' suffix."""
    return f"_{args.name}" if args.name else ""
