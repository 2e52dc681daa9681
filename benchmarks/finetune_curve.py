"""How many labelled images of a new camera it takes to close the gap: the shipped detector
fine-tuned (the README's one-command path, configs/finetune_own.yaml) on N of indonesia's images
and scored on 200 others it never saw. An experiment on copies: the shipped model never trains
on indonesia.

    python benchmarks/finetune_curve.py --sizes 50 100 --steps 600

The split (seeded) and its label files live in runs/finetune_curve/ (ignored by git; the images
stay in ../shared/data). Writes benchmarks/results/finetune_curve.{md,json}.
"""

from __future__ import annotations

import argparse
import csv
import json
import subprocess
import sys
import time
from pathlib import Path

import numpy as np
import yaml

ROOT = Path(__file__).resolve().parents[1]
DATA = ROOT.parent / "shared" / "data" / "indonesia"


def write_split(rows: list[dict], images: list[str], path: Path, split: str) -> None:
    path.parent.mkdir(parents=True, exist_ok=True)
    with open(path, "w", newline="") as f:
        w = csv.DictWriter(f, fieldnames=list(rows[0]))
        w.writeheader()
        for r in rows:
            if r["image"] in images:
                w.writerow({**r, "image": str((DATA / r["image"]).resolve()), "split": split})


def main() -> None:
    from tlr.datasets import read_dataset
    from tlr.detector.runtime import DEFAULT_MODEL, DetectorRuntime
    from tlr.eval.detection import evaluate_detector

    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("--sizes", type=int, nargs="+", default=[50, 100])
    ap.add_argument("--steps", type=int, default=600)
    ap.add_argument("--seed", type=int, default=0)
    args = ap.parse_args()
    rows = list(csv.DictReader(open(DATA / "labels.csv")))
    images = sorted({r["image"] for r in rows})
    order = list(np.random.default_rng(args.seed).permutation(len(images)))
    held_out = [images[i] for i in order[-200:]]
    pool = [images[i] for i in order[:-200]]
    out = ROOT / "runs" / "finetune_curve"
    write_split(rows, held_out, out / "held_out.csv", "val")
    test = read_dataset(out / "held_out.csv")
    base = yaml.safe_load((ROOT / "configs" / "finetune_own.yaml").read_text())
    shipped = DetectorRuntime(threads=2)

    def score(det) -> dict:
        r = evaluate_detector(lambda im: det(im, score_threshold=0.05), test, score_threshold=shipped.score_threshold)
        return {k: r[k] for k in ("precision", "recall", "f1", "ap50", "recall_by_height")}

    results = [{"images": 0, "train_min": 0.0, **score(shipped)}]
    print(results[-1], flush=True)
    for n in args.sizes:
        folder = out / f"n{n}"
        write_split(rows, pool[:n], folder / "train.csv", "train")
        cfg = json.loads(json.dumps(base))
        cfg["data"]["labels"] = [str(folder / "train.csv")]
        cfg["train"].update({"epochs": 1, "steps_per_epoch": args.steps, "out": str(folder), "val_labels": [],
                             "seed": args.seed})
        (folder / "config.yaml").write_text(yaml.safe_dump(cfg, sort_keys=False))
        t0 = time.time()
        for cmd in (["train", "--config", str(folder / "config.yaml")],
                    ["export", str(folder / "last.pt"), "--out", str(folder / "model.onnx"),
                     "--score-threshold", str(shipped.score_threshold), "--pyramid", *map(str, shipped.pyramid)]):
            subprocess.run([sys.executable, "-m", "tlr.cli", *cmd], check=True, cwd=ROOT,
                           stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL)
        minutes = (time.time() - t0) / 60
        results.append({"images": n, "train_min": round(minutes, 1), **score(DetectorRuntime(folder / "model.onnx", threads=2))})
        print(results[-1], flush=True)
    res = ROOT / "benchmarks" / "results"
    (res / "finetune_curve.json").write_text(json.dumps({"steps": args.steps, "held_out_images": len(test),
                                                         "model": str(DEFAULT_MODEL.name), "rows": results}, indent=1))
    lines = ["# Fine-tuning on a new camera: indonesia", "",
             f"Command: `python benchmarks/finetune_curve.py {' '.join(sys.argv[1:])}`", "",
             f"The shipped detector fine-tuned with `configs/finetune_own.yaml` ({args.steps} steps, lr 5e-4) on N of "
             f"indonesia's images; scored on {len(test)} other images of it (seed {args.seed}), score >= "
             f"{shipped.score_threshold:.2f}, pyramid {list(shipped.pyramid)}.", "",
             "| labelled images | train min | P | R | F1 | AP50 | R > 32 px |", "|---|---|---|---|---|---|---|"]
    for r in results:
        lines.append(f"| {r['images'] or '0 (shipped)'} | {r['train_min']} | {r['precision']:.3f} | {r['recall']:.3f} | "
                     f"**{r['f1']:.3f}** | {r['ap50']:.3f} | {r['recall_by_height']['>32']:.3f} |")
    (res / "finetune_curve.md").write_text("\n".join(lines) + "\n")
    print("\n".join(lines))


if __name__ == "__main__":
    main()
