"""Leave-one-source-out: how the detector does on a camera it was not trained on, measured with
the sources we have (issue 14, item 1b; the shipped model on every source is
benchmarks/cross_domain.py).

Equal short trainings from scratch (configs/ablation_table3.yaml: the shipped network, 600 steps
of 16 crops 224x224, lr 2e-3 cosine, the generalising recipe's augmentations), which differ only
in the training sources:

- ``all``: DTLD + Apollo + udacity_site train (the control: every source seen);
- ``no_dtld``, ``no_apollo``, ``no_udacity``: one source left out from the start.

``no_udacity`` is the ablation's ``ours`` row (benchmarks/detector_ablation.py trains on DTLD +
Apollo): its model is reused where it exists. Every row is scored on DTLD val, Apollo val,
udacity_site (all frames; it has no val split, so for rows trained on it that is a fit) and
indonesia (never trained on). Each row's operating point is its best F1 on the val splits of
the sources it was trained on, so a left-out source never chooses its own threshold. The gap
for a source is the control's F1 on it minus the F1 of the row that left it out.

    python benchmarks/leave_one_out.py               # train what is missing, score, write the table
    python benchmarks/leave_one_out.py --rows no_dtld

Writes benchmarks/results/leave_one_out.{json,md}; runs/loso/<row>/ holds each checkpoint and model.
"""

from __future__ import annotations

import argparse
import json
import shutil
import sys
import time
from pathlib import Path

import yaml

sys.path.insert(0, str(Path(__file__).parent))
from _machine import describe, run_logged  # noqa: E402
from cross_domain import best_threshold, pooled_sweep  # noqa: E402

ROOT = Path(__file__).resolve().parents[1]
DATA = ROOT.parent / "shared" / "data"
RESULTS = ROOT / "benchmarks" / "results"
SOURCES = {"dtld": "dtld/labels.csv", "apollo": "apollo/labels.csv", "udacity_site": "udacity_site/labels.csv"}
ROWS = {"all": ("dtld", "apollo", "udacity_site"), "no_dtld": ("apollo", "udacity_site"),
        "no_apollo": ("dtld", "udacity_site"), "no_udacity": ("dtld", "apollo")}
LEFT_OUT = {"no_dtld": "dtld", "no_apollo": "apollo", "no_udacity": "udacity_site"}
SETS = (("dtld", "dtld/labels.csv", "val"), ("apollo", "apollo/labels.csv", "val"),
        ("udacity_site", "udacity_site/labels.csv", None), ("indonesia", "indonesia/labels.csv", None))
WITH_VAL = ("dtld", "apollo")


def row_config(base: dict, name: str) -> dict:
    cfg = json.loads(json.dumps(base))
    cfg["data"]["labels"] = [f"../shared/data/{SOURCES[s]}" for s in ROWS[name]]
    cfg["train"]["out"] = f"runs/loso/{name}"
    return cfg


def score(model: Path, trained_on: tuple[str, ...]) -> dict:
    """Predict every image once down to score 0.05; the operating point is the best F1 on the
    pooled val splits of the sources trained on; every set is counted at it."""
    from tlr.datasets import filter_split, read_dataset
    from tlr.detector.runtime import DetectorRuntime
    from tlr.eval.detection import evaluate_detector

    det = DetectorRuntime(model, threads=2, pyramid=[])
    found, samples_of, sweeps = {}, {}, {}
    for name, labels, split in SETS:
        samples = read_dataset(DATA / labels)
        samples = filter_split(samples, split) if split else samples
        found[name], samples_of[name] = [], samples

        def predict(im, out=found[name]):
            out.append(det(im, score_threshold=0.05))
            return out[-1]
        sweeps[name] = evaluate_detector(predict, samples, score_threshold=0.5)["threshold_sweep_counts"]
    thr = best_threshold(pooled_sweep([{"threshold_sweep_counts": sweeps[s]} for s in WITH_VAL if s in trained_on]))["threshold"]
    out = {"threshold": thr, "chosen_on": [f"{s} val" for s in WITH_VAL if s in trained_on], "sets": {}}
    for name, _, _ in SETS:
        it = iter(found[name])
        r = evaluate_detector(lambda im: next(it), samples_of[name], score_threshold=thr)
        best = max(r["threshold_sweep"], key=lambda c: c["f1"])
        out["sets"][name] = {k: r[k] for k in ("tp", "fp", "fn", "precision", "recall", "f1", "ap50", "recall_by_height")}
        out["sets"][name]["best"] = {"threshold": best["threshold"], "f1": best["f1"]}
    return out


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("--rows", nargs="+", choices=list(ROWS), default=list(ROWS))
    args = ap.parse_args()
    if not DATA.is_dir():
        sys.exit(f"error: {DATA} not found (the shared data sets)")
    base = yaml.safe_load((ROOT / "configs" / "ablation_table3.yaml").read_text())
    path = RESULTS / "leave_one_out.json"
    results = json.loads(path.read_text()) if path.exists() else {"rows": {}}
    results.update({"machine": describe(), "date": time.strftime("%Y-%m-%d"),
                    "command": "python benchmarks/leave_one_out.py " + " ".join(sys.argv[1:]),
                    "budget": {k: base["train"][k] for k in ("epochs", "steps_per_epoch", "batch_size", "lr", "seed")}
                    | {"crop": [base["data"]["crop_width"], base["data"]["crop_height"]]}})
    for name in args.rows:
        cfg = row_config(base, name)
        folder = ROOT / cfg["train"]["out"]
        folder.mkdir(parents=True, exist_ok=True)
        (folder / "config.yaml").write_text(yaml.safe_dump(cfg, sort_keys=False))
        log = folder / "run.log"
        ablation = ROOT / "runs" / "table3" / "ours"   # the same config: DTLD + Apollo
        if name == "no_udacity" and not (folder / "model.onnx").exists() and (ablation / "model.onnx").exists():
            shutil.copy(ablation / "model.onnx", folder / "model.onnx")
            shutil.copy(ablation / "train_min.txt", folder / "train_min.txt")
            (folder / "reused.txt").write_text(f"model of {ablation} (benchmarks/detector_ablation.py, row ours)\n")
        if not (folder / "model.onnx").exists():
            t0 = time.time()
            py = sys.executable
            run_logged([py, "-m", "tlr.cli", "train", "--config", str(folder / "config.yaml"), "--resume"], log, ROOT)
            (folder / "train_min.txt").write_text(f"{(time.time() - t0) / 60:.2f}\n")
            run_logged([py, "-m", "tlr.cli", "export", str(folder / "last.pt"), "--out", str(folder / "model.onnx")],
                       log, ROOT)
        m = score(folder / "model.onnx", ROWS[name])
        m.update({"trained_on": list(ROWS[name]), "train_min": round(float((folder / "train_min.txt").read_text()), 1)})
        results["rows"][name] = m
        path.write_text(json.dumps(results, indent=1))
        write_table(results)
        print(f"{name}: " + ", ".join(f"{s} {v['f1']:.3f}" for s, v in m["sets"].items()) + f" at {m['threshold']:.2f}",
              flush=True)
    print((RESULTS / "leave_one_out.md").read_text())


def write_table(results: dict) -> None:
    rows, b = results["rows"], results["budget"]
    fmt = lambda v: "-" if v is None else f"{v:.3f}"
    lines = ["# Leave-one-source-out: the detector on a source it was not trained on", "",
             f"Machine: {results['machine']}; {results['date']}", f"Command: `{results['command']}`", "",
             f"Every row: the shipped network from scratch, {b['epochs'] * b['steps_per_epoch']} steps of "
             f"{b['batch_size']} crops {b['crop'][0]}x{b['crop'][1]} (lr {b['lr']}, seed {b['seed']}; "
             "configs/ablation_table3.yaml), differing only in the sources trained on. F1 at each row's operating "
             "point (its best F1 on the val splits of its own sources); **bold**: the source the row left out. "
             "udacity_site has no val split: for rows trained on it, its column is a fit. indonesia is never "
             "trained on.", "",
             "| row | trained on | thr | DTLD val F1 | Apollo val F1 | udacity_site F1 | indonesia F1 | indonesia R > 32 | train min |",
             "|---|---|---|---|---|---|---|---|---|"]
    for name, r in rows.items():
        cells = []
        for s in ("dtld", "apollo", "udacity_site", "indonesia"):
            v = f"{r['sets'][s]['f1']:.3f}"
            cells.append(f"**{v}**" if LEFT_OUT.get(name) == s else v)
        lines.append(f"| {name} | {' + '.join(r['trained_on'])} | {r['threshold']:.2f} | " + " | ".join(cells) +
                     f" | {fmt(r['sets']['indonesia']['recall_by_height']['>32'])} | {r['train_min']} |")
    if "all" in rows:
        lines += ["", "The gap on each source: F1 of the control (`all`, trained on it) minus F1 of the row that left "
                      "it out.", "", "| left out | control F1 | left-out F1 | gap |", "|---|---|---|---|"]
        for name, s in LEFT_OUT.items():
            if name in rows:
                a, z = rows["all"]["sets"][s]["f1"], rows[name]["sets"][s]["f1"]
                lines.append(f"| {s} | {a:.3f} | {z:.3f} | {a - z:+.3f} |")
    (RESULTS / "leave_one_out.md").write_text("\n".join(lines) + "\n")


if __name__ == "__main__":
    main()
