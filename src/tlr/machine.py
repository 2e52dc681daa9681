"""A one-line description of the machine (CPU, cores, the vector extensions that decide which
inference and training paths are fast), for results files and report figures."""

import os
import platform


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
        flags = ", ".join(x for x in ("avx512f", "avx512_bf16", "amx_bf16", "avx2") if x in text)
    except OSError:
        pass
    return f"{cpu}; {os.cpu_count()} logical cores; {flags}; Python {platform.python_version()}; {platform.system()}"
