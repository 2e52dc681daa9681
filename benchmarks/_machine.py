"""A description of the machine a benchmark ran on, for its results file; the synthetic drives
the pipeline benchmarks share."""

import os
import platform
from pathlib import Path


def describe() -> str:
    cpu = platform.processor() or platform.machine()
    try:
        with open("/proc/cpuinfo") as f:
            for line in f:
                if line.startswith("model name"):
                    cpu = line.split(":", 1)[1].strip()
                    break
    except OSError:
        pass
    flags = ""
    try:
        with open("/proc/cpuinfo") as f:
            text = f.read()
        flags = ", ".join(x for x in ("avx512f", "amx_bf16", "avx2") if x in text)
    except OSError:
        pass
    return f"{cpu}; {os.cpu_count()} logical cores; {flags}; Python {platform.python_version()}; {platform.system()}"


def pipeline_drive(seed: int, frames: int = 300) -> Path:
    """The folder of the synthetic 1280x720 drive the pipeline benchmarks share (written on first
    use into benchmarks/.cache): ``labels.csv`` and ``frames/``."""
    from tlr.synth.generator import SynthConfig, write_synth

    folder = Path(__file__).resolve().parent / ".cache" / f"pipe_synth_{seed}_{frames}"
    if not (folder / "labels.csv").exists():
        write_synth(SynthConfig(frames=frames, seed=seed, flashing_prob=0.2), folder)
    return folder
