"""The paper's detector ablation (Tables 3 and 4) at one equal budget, beside the paper's numbers.

Every row trains from scratch with configs/ablation_table3.yaml (same data, steps, crops, input
size, schedule and seed) and changes one thing: the Table 3 variant (Ours, MF, BR, MU, MFBR), the
fusion of the shipped network (Add against Concat, the paper's claim), or its width multiplier.
The winner and the runner-up (by in-domain val F1) are trained again with a second seed so the
spread shows. Each row is scored on the in-domain val splits (DTLD Duesseldorf + Kassel, Apollo
80-99) and on the cross-domain split: sources left out of training (udacity_site, indonesia), at
its own operating point chosen on in-domain val (best F1 there) and by AP50 (no threshold).
Frames per second: the whole detect call on a 1280x720 frame through the runtime (ONNX, 2
threads), all rows timed side by side in one pass after training.

    python benchmarks/detector_ablation.py                 # train + score what is missing, then time
    python benchmarks/detector_ablation.py --rows ours mf  # some rows only
    python benchmarks/detector_ablation.py --speed-only    # re-time every trained row

A row whose metrics exist is skipped (re-run safe; runs/table3/<row>/ holds its checkpoint and
model). Writes benchmarks/results/detector_ablation.{json,md} and, per row,
benchmarks/results/detector_ablation/<row>.{yaml,json} (its config and its metrics).
"""

from __future__ import annotations

import argparse
import json
import sys
import time
from pathlib import Path

import yaml

sys.path.insert(0, str(Path(__file__).parent))
from _machine import describe, run_logged  # noqa: E402

ROOT = Path(__file__).resolve().parents[1]
DATA = ROOT.parent / "shared" / "data"
RESULTS = ROOT / "benchmarks" / "results"
ROWS = {  # name: overrides of configs/ablation_table3.yaml (model.*, train.seed)
    "ours": {},
    "ours_concat": {"fusion": "concat"},
    "br": {"variant": "br"},
    "mu": {"variant": "mu"},
    "mf": {"variant": "mf"},
    "mfbr": {"variant": "mfbr"},
}
EXTRA = {  # width multiplier of the shipped network (0.5 shipped)
    "ours_w0.25": {"width": 0.25},
    "ours_w1.0": {"width": 1.0},
}
SETS = (("dtld val", "dtld/labels.csv", "val", "val"), ("apollo val", "apollo/labels.csv", "val", "val"),
        ("udacity_site", "udacity_site/labels.csv", None, "cross"), ("indonesia", "indonesia/labels.csv", None, "cross"))
#: the paper's Table 4 (its own test set, Titan Xp): precision, recall, FPS
PAPER = {"ours": (0.853, 0.842, 17.92), "mf": (0.845, 0.838, 15.75), "br": (0.878, 0.803, 16.08),
         "mu": (0.866, 0.748, 18.98), "mfbr": (0.894, 0.829, 12.94)}


def run(cmd: list[str], log: Path) -> None:
    run_logged(cmd, log, ROOT)


def row_config(base: dict, name: str, overrides: dict) -> dict:
    cfg = json.loads(json.dumps(base))
    over = dict(overrides)
    seed = over.pop("seed", None)
    cfg["model"].update(over)
    if seed is not None:
        cfg["train"]["seed"] = seed
    cfg["train"]["out"] = f"runs/table3/{name}"
    return cfg


def f1_of(tp: int, fp: int, fn: int) -> tuple[float, float, float]:
    p, r = tp / max(1, tp + fp), tp / max(1, tp + fn)
    return p, r, 2 * p * r / max(1e-12, p + r)


def score(model: Path) -> dict:
    """Predict every image once (down to score 0.05), pick the operating point on the pooled
    in-domain val sweep, then count at it on every set."""
    from tlr.datasets import filter_split, read_dataset
    from tlr.detector.runtime import DetectorRuntime
    from tlr.eval.detection import evaluate_detector

    det = DetectorRuntime(model, threads=2, pyramid=[])
    cache = {}
    sets = []
    for name, labels, split, kind in SETS:
        samples = read_dataset(DATA / labels)
        samples = filter_split(samples, split) if split else samples
        found = []

        def predict(im, found=found):
            found.append(det(im, score_threshold=0.05))
            return found[-1]
        r = evaluate_detector(predict, samples, score_threshold=0.5)
        cache[name] = found
        sets.append((name, kind, samples, r))
    val_sweeps = [r["threshold_sweep_counts"] for _, k, _, r in sets if k == "val"]
    pooled = [{"threshold": cs[0]["threshold"], **{c: sum(x[c] for x in cs) for c in ("tp", "fp", "fn")}}
              for cs in zip(*val_sweeps)]
    best = max(pooled, key=lambda c: f1_of(c["tp"], c["fp"], c["fn"])[2])
    thr = best["threshold"]
    out = {"threshold": thr, "sets": {}}
    for name, kind, samples, _ in sets:   # counts and recall by height at the chosen threshold
        # a second count at the chosen operating point, from the first pass's predictions
        it = iter(cache[name])
        r = evaluate_detector(lambda im: next(it), samples, score_threshold=thr)
        out["sets"][name] = {"kind": kind, **{k: r[k] for k in ("tp", "fp", "fn", "precision", "recall", "f1", "ap50",
                                                                 "state_accuracy", "recall_by_height", "boxes_by_height")}}
    for kind in ("val", "cross"):
        sel = [s for s in out["sets"].values() if s["kind"] == kind]
        tp, fp, fn = (sum(s[c] for s in sel) for c in ("tp", "fp", "fn"))
        p, r, f = f1_of(tp, fp, fn)
        by_h = {}
        for b in ("<16", "16-32", ">32"):
            n = sum(s["boxes_by_height"][b] for s in sel)
            hit = sum(round((s["recall_by_height"][b] or 0) * s["boxes_by_height"][b]) for s in sel)
            by_h[b] = hit / n if n else None
        ap = sum(s["ap50"] * (s["tp"] + s["fn"]) for s in sel) / max(1, sum(s["tp"] + s["fn"] for s in sel))
        out[kind] = {"tp": tp, "fp": fp, "fn": fn, "precision": p, "recall": r, "f1": f,
                     "ap50_mean_by_lights": ap, "recall_by_height": by_h}
    return out


def time_rows(names: list[str], repeat: int) -> dict[str, float]:
    """Frames/s of the whole detect call on one 1280x720 frame, every row in turn, rounds interleaved."""
    import cv2
    import numpy as np

    from tlr.datasets import filter_split, read_dataset
    from tlr.detector.runtime import DetectorRuntime
    from tlr.io.files import read_image

    img = read_image(filter_split(read_dataset(DATA / "dtld/labels.csv"), "val")[0].image)
    frame = cv2.resize(img, (1280, 720))
    dets = {n: DetectorRuntime(ROOT / "runs" / "table3" / n / "model.onnx", threads=2, pyramid=[]) for n in names}
    for d in dets.values():
        for _ in range(3):
            d(frame)
    times = {n: [] for n in names}
    for _ in range(repeat):
        for n, d in dets.items():
            t = time.perf_counter()
            d(frame)
            times[n].append(time.perf_counter() - t)
    return {n: float(1.0 / np.median(t)) for n, t in times.items()}


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("--rows", nargs="+", default=None, help=f"rows to run (default: {', '.join(ROWS)}, the seeds, "
                                                              f"then {', '.join(EXTRA)})")
    ap.add_argument("--no-seeds", action="store_true", help="skip the second seeds of the winner and runner-up")
    ap.add_argument("--no-extra", action="store_true", help=f"skip {', '.join(EXTRA)}")
    ap.add_argument("--speed-only", action="store_true")
    ap.add_argument("--repeat", type=int, default=30)
    args = ap.parse_args()
    if not DATA.is_dir():
        sys.exit(f"error: {DATA} not found (the shared data sets)")
    base = yaml.safe_load((ROOT / "configs" / "ablation_table3.yaml").read_text())
    per_row = RESULTS / "detector_ablation"
    per_row.mkdir(parents=True, exist_ok=True)
    results_path = RESULTS / "detector_ablation.json"
    results = json.loads(results_path.read_text()) if results_path.exists() else {"rows": {}}
    results.update({"machine": describe(), "date": time.strftime("%Y-%m-%d"),
                    "command": "python benchmarks/detector_ablation.py " + " ".join(sys.argv[1:]),
                    "budget": {k: base["train"][k] for k in ("epochs", "steps_per_epoch", "batch_size", "lr", "seed")}
                    | {"crop": [base["data"]["crop_width"], base["data"]["crop_height"]],
                       "input": [base["model"]["input_width"], base["model"]["input_height"]]}})
    py = sys.executable

    def do(name: str, overrides: dict) -> None:
        if name in results["rows"]:
            print(f"{name}: done before, skipped", flush=True)
            return
        cfg = row_config(base, name, overrides)
        folder = ROOT / cfg["train"]["out"]
        folder.mkdir(parents=True, exist_ok=True)
        (folder / "config.yaml").write_text(yaml.safe_dump(cfg, sort_keys=False))
        (per_row / f"{name}.yaml").write_text(yaml.safe_dump(cfg, sort_keys=False))
        log = folder / "run.log"
        t0 = time.time()
        if not (folder / "model.onnx").exists():
            run([py, "-m", "tlr.cli", "train", "--config", str(folder / "config.yaml"), "--resume"], log)
            train_min = (time.time() - t0) / 60
            run([py, "-m", "tlr.cli", "export", str(folder / "last.pt"), "--out", str(folder / "model.onnx")], log)
            (folder / "train_min.txt").write_text(f"{train_min:.2f}\n")
        train_min = float((folder / "train_min.txt").read_text())
        from tlr.detector.config import ModelConfig
        from tlr.detector.model import Detector, count_parameters
        params = count_parameters(Detector(ModelConfig(**cfg["model"])))
        m = score(folder / "model.onnx")
        m.update({"row": name, "overrides": overrides, "train_min": round(train_min, 1),
                  "params": params, "model_bytes": (folder / "model.onnx").stat().st_size})
        (per_row / f"{name}.json").write_text(json.dumps(m, indent=1))
        results["rows"][name] = m
        results_path.write_text(json.dumps(results, indent=1))
        write_table(results)
        print(f"{name}: val F1 {m['val']['f1']:.3f} cross F1 {m['cross']['f1']:.3f} at {m['threshold']:.2f} "
              f"({train_min:.1f} min)", flush=True)

    if not args.speed_only:
        names = args.rows or list(ROWS)
        for name in names:
            if name in ROWS or name in EXTRA:
                do(name, {**ROWS, **EXTRA}[name])
            elif "_seed" in name:
                row, seed = name.split("_seed")
                do(name, {**ROWS.get(row, {}), "seed": int(seed)})
            else:
                sys.exit(f"error: unknown row {name!r}")
        if args.rows is None and not args.no_seeds:
            ranked = sorted((n for n in ROWS if n in results["rows"]), key=lambda n: -results["rows"][n]["val"]["f1"])
            for name in ranked[:2]:
                do(f"{name}_seed1", {**ROWS[name], "seed": 1})
        if args.rows is None and not args.no_extra:
            for name, over in EXTRA.items():
                do(name, over)
    trained = [n for n in results["rows"] if (ROOT / "runs" / "table3" / n / "model.onnx").exists()]
    if trained:
        fps = time_rows(trained, args.repeat)
        for n, v in fps.items():
            results["rows"][n]["fps_1280x720"] = round(v, 1)
        results["speed"] = {"machine": describe(), "date": time.strftime("%Y-%m-%d"), "repeat": args.repeat}
        results_path.write_text(json.dumps(results, indent=1))
    write_table(results)
    print((RESULTS / "detector_ablation.md").read_text())


def write_table(results: dict) -> None:
    b = results["budget"]
    steps = b["epochs"] * b["steps_per_epoch"]
    rows = results["rows"]
    fmt = lambda v: "-" if v is None else f"{v:.3f}"
    lines = ["# The paper's detector ablation (Tables 3 and 4) at one equal budget", "",
             f"Machine: {results['machine']}; {results['date']}", f"Command: `{results['command']}`", "",
             f"Every row: from scratch, {steps} steps of {b['batch_size']} crops {b['crop'][0]}x{b['crop'][1]} "
             f"(lr {b['lr']} cosine, seed {b['seed']} unless named), network input {b['input'][0]}x{b['input'][1]}, "
             "trained on DTLD + Apollo train (configs/ablation_table3.yaml). **val**: DTLD Duesseldorf + Kassel and "
             "Apollo 80-99; **cross**: udacity_site + indonesia, sources left out of training. Each row's operating "
             "point is its best F1 on val; cross is counted at it. FPS: the whole detect call at 1280x720 "
             "(runtime, 2 threads, no pyramid), all rows timed side by side. Train min: wall time, with other work "
             "sharing the two cores at times. The budget is short (the shipped model "
             "trained about 15x longer): it ranks designs by how fast they learn as well as by capacity.", "",
             "| row | params | train min | thr | val TP | FP | FN | P | R | **F1** | R < 16 | R 16-32 | R > 32 | "
             "cross TP | FP | FN | P | R | **F1** | R > 32 | FPS 1280x720 | paper P / R / FPS |",
             "|---|---|---|---|---|---|---|---|---|---|---|---|---|---|---|---|---|---|---|---|---|---|"]
    for name, r in rows.items():
        v, c = r["val"], r["cross"]
        paper = PAPER.get(name)
        lines.append(
            f"| {name} | {(r.get('params') or 0) / 1e6:.2f} M | {r['train_min']} | {r['threshold']:.2f} | {v['tp']} | "
            f"{v['fp']} | {v['fn']} | {v['precision']:.3f} | {v['recall']:.3f} | **{v['f1']:.3f}** | "
            f"{fmt(v['recall_by_height']['<16'])} | {fmt(v['recall_by_height']['16-32'])} | "
            f"{fmt(v['recall_by_height']['>32'])} | {c['tp']} | {c['fp']} | {c['fn']} | {c['precision']:.3f} | "
            f"{c['recall']:.3f} | **{c['f1']:.3f}** | {fmt(c['recall_by_height']['>32'])} | "
            f"{r.get('fps_1280x720', '-')} | " + (f"{paper[0]:.3f} / {paper[1]:.3f} / {paper[2]:.1f} |" if paper else "- |"))
    seeds = [n for n in rows if "_seed" in n]
    if seeds:
        lines += ["", "Seed spread (seed 0 and seed 1 of the winner and the runner-up):", "",
                  "| row | val F1 seed 0 | seed 1 | mean | cross F1 seed 0 | seed 1 | mean |", "|---|---|---|---|---|---|---|"]
        for s in seeds:
            n = s.split("_seed")[0]
            if n in rows:
                a, z = rows[n], rows[s]
                lines.append(f"| {n} | {a['val']['f1']:.3f} | {z['val']['f1']:.3f} | {(a['val']['f1'] + z['val']['f1']) / 2:.3f} | "
                             f"{a['cross']['f1']:.3f} | {z['cross']['f1']:.3f} | {(a['cross']['f1'] + z['cross']['f1']) / 2:.3f} |")
    if "speed" in results:
        lines += ["", f"Speed timed on: {results['speed']['machine']}; {results['speed']['date']}, "
                      f"median of {results['speed']['repeat']} calls."]
    lines += ["", "Paper: its own test set on a Titan Xp (Table 4); only the ranking is comparable."]
    (RESULTS / "detector_ablation.md").write_text("\n".join(lines) + "\n")


if __name__ == "__main__":
    main()
