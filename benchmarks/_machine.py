"""A description of the machine a benchmark ran on, for its results file; the synthetic drives
the pipeline benchmarks share."""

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
