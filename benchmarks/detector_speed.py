"""Detector latency at 1280x720 input per backend: PyTorch eager (fp32, bf16 autocast), ONNX
Runtime fp32, OpenVINO fp32 / bf16, and the INT8 model on ONNX Runtime and OpenVINO. Median over
repeated runs after warm-up, for the whole detect call (letterbox, inference, decode, NMS).

    python benchmarks/detector_speed.py --checkpoint runs/soup34/last.pt \
        --model src/tlr/models/detector.onnx --int8 runs/soup34/detector_int8.onnx

Writes benchmarks/results/detector_speed.{md,json}.
"""

from __future__ import annotations

import argparse
import json
import statistics
import sys
import time
from pathlib import Path

import numpy as np

sys.path.insert(0, str(Path(__file__).parent))
from _machine import describe  # noqa: E402

ROOT = Path(__file__).resolve().parents[1]


def frame() -> np.ndarray:
    from tlr.synth.generator import SynthConfig, generate
    return next(iter(generate(SynthConfig(frames=1, seed=3))))[1]


def timeit(fn, x, warmup: int, repeat: int) -> dict:
    for _ in range(warmup):
        fn(x)
    ts = []
    for _ in range(repeat):
        t = time.perf_counter()
        fn(x)
        ts.append(time.perf_counter() - t)
    med = statistics.median(ts)
    return {"median_ms": 1000 * med, "p90_ms": 1000 * sorted(ts)[int(0.9 * len(ts)) - 1], "fps": 1 / med}


def main() -> None:
    ap = argparse.ArgumentParser()
    ap.add_argument("--checkpoint", default=str(ROOT / "runs" / "soup34" / "last.pt"))
    ap.add_argument("--model", default=str(ROOT / "src" / "tlr" / "models" / "detector.onnx"))
    ap.add_argument("--int8", default=str(ROOT / "runs" / "soup34" / "detector_int8.onnx"))
    ap.add_argument("--threads", type=int, nargs="+", default=[1, 2])
    ap.add_argument("--repeat", type=int, default=50)
    ap.add_argument("--pyramid", type=float, nargs="+", help="also time OpenVINO bf16 with these pyramid scales")
    ap.add_argument("--verifier", action="store_true",
                    help="also time OpenVINO fp32 and bf16 with the model's pyramid, without and with the shipped verifier")
    ap.add_argument("--name", default="", help="results file suffix (detector_speed_NAME.md)")
    args = ap.parse_args()
    x = frame()
    rows = []
    from tlr.detector.runtime import DetectorRuntime
    for threads in args.threads:
        for name, path, backend in (("ONNX Runtime fp32", args.model, "onnxruntime"),
                                    ("OpenVINO fp32", args.model, "openvino-fp32"),
                                    ("OpenVINO bf16", args.model, "openvino"),
                                    ("ONNX Runtime INT8", args.int8, "onnxruntime"),
                                    ("OpenVINO INT8", args.int8, "openvino-fp32")):
            if not Path(path).exists():
                continue
            variants = [(name, (), "none")]
            if args.pyramid and name == "OpenVINO bf16":
                variants.append((f"OpenVINO bf16 + pyramid {' '.join(map(str, args.pyramid))}", tuple(args.pyramid), "none"))
            if args.verifier and name.startswith("OpenVINO") and path == args.model:
                variants += [(f"{name} + the model's pyramid", None, "none"),
                             (f"{name} + the model's pyramid + verifier", None, "auto")]
            for label, pyramid, verifier in variants:
                det = DetectorRuntime(path, backend=backend, threads=threads, pyramid=pyramid, verifier=verifier)
                r = timeit(det, x, 5, args.repeat)
                rows.append({"backend": label, "resolved": det.backend, "threads": threads, **r})
                print(f"{label:20s} threads {threads}: {r['median_ms']:.1f} ms ({r['fps']:.0f} FPS)", flush=True)
        if Path(args.checkpoint).exists():
            import torch
            from tlr.detector.export import load_checkpoint
            from tlr.detector.train import TorchPredictor
            torch.set_num_threads(threads)
            model, exp, _ = load_checkpoint(args.checkpoint)
            pred = TorchPredictor(model, exp, exp.detect.score_threshold)
            r = timeit(pred, x, 3, max(10, args.repeat // 3))
            rows.append({"backend": "PyTorch eager fp32", "threads": threads, **r})
            print(f"PyTorch eager fp32   threads {threads}: {r['median_ms']:.1f} ms", flush=True)

            def bf16(f):
                with torch.autocast("cpu", dtype=torch.bfloat16):
                    return pred(f)
            model.to(memory_format=torch.channels_last)
            r = timeit(bf16, x, 3, max(10, args.repeat // 3))
            rows.append({"backend": "PyTorch eager bf16 (autocast, channels_last)", "threads": threads, **r})
            print(f"PyTorch eager bf16   threads {threads}: {r['median_ms']:.1f} ms", flush=True)
    meta = DetectorRuntime(args.model, backend="onnxruntime", verifier="none").meta
    lines = ["# Detector latency at 1280x720 input", "", f"Machine: {describe()}",
             f"Model: `{Path(args.model).name}`, network input {meta['tlr_input_size'][0]}x{meta['tlr_input_size'][1]}, "
             f"width {meta['tlr_config']['model']['width']}, variant {meta['tlr_config']['model']['variant']}",
             "Timed: the whole detect call on one 1280x720 BGR frame (letterbox, inference, numpy decode, NMS); "
             f"median of {args.repeat} runs after warm-up.", "Command: `python benchmarks/detector_speed.py "
             + " ".join(sys.argv[1:]) + "`", "",
             "| backend | threads | median ms | p90 ms | FPS |", "|---|---|---|---|---|"]
    lines += [f"| {r['backend']} | {r['threads']} | {r['median_ms']:.1f} | {r['p90_ms']:.1f} | {r['fps']:.0f} |" for r in rows]
    out = ROOT / "benchmarks" / "results"
    out.mkdir(parents=True, exist_ok=True)
    stem = "detector_speed" + (f"_{args.name}" if args.name else "")
    (out / f"{stem}.md").write_text("\n".join(lines) + "\n")
    (out / f"{stem}.json").write_text(json.dumps({"machine": describe(), "rows": rows}, indent=1))
    print(f"wrote {out / (stem + '.md')}")


if __name__ == "__main__":
    main()
