"""The generalising recipe, one change at a time, at one equal budget: each variant fine-tunes the
detector shipped before it (v1) for the same steps, seed and schedule, and is scored by
``cross_domain.py`` (in-domain val, udacity_site, never-seen indonesia).

    git show 72d78af:src/tlr/models/detector.onnx > runs/detector_v1.onnx
    python benchmarks/detector_recipe_ablation.py --steps 1200          # about 12 min a variant here

Variants: ``control`` (v1's own recipe: configs/detector_stage3.yaml's data settings), ``all``
(configs/detector_general.yaml), and ``all`` without each group in turn: ``no_sizes``
(light_heights, background_scale), ``no_photometric`` (white balance, gamma, saturation, haze,
vignette, JPEG), ``no_aspect``, ``no_paste``; and ``all`` with one addition: ``plus_rendered``
(rendered heads of 12-240 px, dark ones too, pasted into 30 % of the crops: data.paste_synth), and
the same heads in 15 % of the crops, into any (``plus_rendered_15``) or only into those without a
real light (``plus_rendered_empty``: data.paste_synth_empty); and ``plus_mined_dontcare`` (the
shipped detector's confident detections that match no label in the training images, most of them
real lights the labels left out, as don't-care boxes: data.mined, mined first with ``tlr mine
--labels <the three label files> --split train --out runs/mined.json``); and ``plus_distractors``
(rendered hard negatives: sign panels, some flush beside a light, tail lights, street lamps,
wires, branches, in 30 % of the crops: data.paste_distractors), and ``plus_rendered_distractors``
(both).
``--tag`` keeps a second measurement of a variant apart (another machine: the rows of one table
compare only within one tag). A variant whose results exist is skipped (re-run safe).
Writes benchmarks/results/detector_recipe_ablation.{json,md}.
"""

from __future__ import annotations

import argparse
import json
import sys
import time
from pathlib import Path

import yaml

sys.path.insert(0, str(Path(__file__).parent))
from _machine import run_logged  # noqa: E402

ROOT = Path(__file__).resolve().parents[1]
OFF = {
    "control": {"light_heights": None, "background_scale": None, "aspect_jitter": 0.0, "white_balance": 0.0,
                "gamma": 0.0, "saturation": 0.0, "haze": 0.0, "vignette": 0.0, "jpeg": 0.0, "paste_lights": 0.0,
                "scale_jitter": [0.6, 2.0]},
    "all": {},
    "no_sizes": {"light_heights": None, "background_scale": None, "scale_jitter": [0.6, 2.0]},
    "no_photometric": {"white_balance": 0.0, "gamma": 0.0, "saturation": 0.0, "haze": 0.0, "vignette": 0.0, "jpeg": 0.0},
    "no_aspect": {"aspect_jitter": 0.0},
    "no_paste": {"paste_lights": 0.0},
    "plus_rendered": {"paste_synth": 0.3},   # rendered heads of every size and state pasted in (tlr.detector.data)
    # the same heads in half as many crops (15 %): into any crop, or only into the crops without a real light
    # (about 15 % of them), which leaves every real light's crop as it was
    "plus_rendered_15": {"paste_synth": 0.15},
    "plus_rendered_empty": {"paste_synth": 1.0, "paste_synth_empty": True},
    # the shipped detector's confident detections that match no label in the training images (tlr mine ... --out
    # runs/mined.json; most of them on DTLD are real lights left unlabelled): as don't-care boxes
    "plus_mined_dontcare": {"mined": "runs/mined.json", "mined_dontcare": True},
    # rendered hard negatives in 30 % of the crops: signs (half flush beside a light), tail lights, street lamps,
    # wires, branches (data.paste_distractors)
    "plus_distractors": {"paste_distractors": 0.3},
    "plus_rendered_distractors": {"paste_synth": 0.3, "paste_distractors": 0.3},   # the two together
}


def run(cmd: list[str], log: Path) -> None:
    run_logged(cmd, log, ROOT)


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("--steps", type=int, default=1200)
    ap.add_argument("--variants", nargs="+", default=list(OFF))
    ap.add_argument("--init", default="runs/detector_v1.onnx")
    ap.add_argument("--out", default="runs/ablation")
    ap.add_argument("--tag", default="", help="a name for this set of measurements (e.g. the machine)")
    ap.add_argument("--seed", type=int, default=5, help="training seed (5: the table's first rows)")
    args = ap.parse_args()
    base = yaml.safe_load((ROOT / "configs" / "detector_general.yaml").read_text())
    results_path = ROOT / "benchmarks" / "results" / "detector_recipe_ablation.json"
    results = json.loads(results_path.read_text()) if results_path.exists() else {}
    py = sys.executable
    for name in args.variants:
        key = f"{name}@{args.steps}" + (f"/{args.tag}" if args.tag else "") + (f"/seed{args.seed}" if args.seed != 5 else "")
        if key in results:
            print(f"{key}: done before, skipped")
            continue
        folder = ROOT / args.out / ((f"{name}_{args.tag}" if args.tag else name) + (f"_seed{args.seed}" if args.seed != 5 else ""))
        folder.mkdir(parents=True, exist_ok=True)
        cfg = json.loads(json.dumps(base))
        cfg["data"].update(OFF[name])
        cfg["train"].update({"seed": args.seed, "epochs": 1, "steps_per_epoch": args.steps, "out": str(folder), "init_from": args.init,
                             "val_labels": [], "warmup_steps": 50})
        # the synthetic stills are shared: generated once, by the first variant
        (folder / "config.yaml").write_text(yaml.safe_dump(cfg, sort_keys=False))
        shared = ROOT / args.out / "synth_cache"
        for sub in ("synth", "synth_paste"):
            if (shared / sub).exists() and not (folder / sub).exists():
                (folder / sub).symlink_to(shared / sub, target_is_directory=True)
        t0 = time.time()
        log = folder / "run.log"
        run([py, "-m", "tlr.cli", "train", "--config", str(folder / "config.yaml")], log)
        train_min = (time.time() - t0) / 60
        for sub in ("synth", "synth_paste"):
            if not (shared / sub).exists() and (folder / sub).is_dir() and not (folder / sub).is_symlink():
                shared.mkdir(parents=True, exist_ok=True)
                (folder / sub).rename(shared / sub)
                (folder / sub).symlink_to(shared / sub, target_is_directory=True)
        run([py, "-m", "tlr.cli", "export", str(folder / "last.pt"), "--out", str(folder / "model.onnx"),
             "--score-threshold", "0.5"], log)
        tag = f"ablation_{name}_{args.steps}" + (f"_{args.tag}" if args.tag else "") + (f"_seed{args.seed}" if args.seed != 5 else "")
        run([py, str(ROOT / "benchmarks" / "cross_domain.py"), "--model", str(folder / "model.onnx"), "--name", tag], log)
        cd = json.loads((ROOT / "benchmarks" / "results" / f"cross_domain_{tag}.json").read_text())
        sets = {r["set"]: r for r in cd["sets"]}
        results[key] = {"variant": name, "tag": args.tag, "seed": args.seed, "machine": cd["machine"], "steps": args.steps, "train_min": round(train_min, 1),
                        "data": cfg["data"], "summary": cd["summary"],
                        "sets": {k: {m: v[m] for m in ("precision", "recall", "f1", "ap50", "recall_by_height",
                                                       "best_threshold")} for k, v in sets.items()}}
        results_path.write_text(json.dumps(results, indent=1))
        write_table(results, results_path.with_suffix(".md"))
        print(f"{key}: in-domain F1 {cd['summary']['in_domain_val_f1']:.3f}, indonesia F1 "
              f"{sets['indonesia']['f1']:.3f}", flush=True)


def write_table(results: dict, path: Path) -> None:
    lines = ["# The generalising recipe, one change at a time (equal budget)", "",
             "Each row fine-tunes the detector shipped before this recipe (v1: `git show 72d78af:src/tlr/models/detector.onnx`) "
             "for the same steps, lr 1e-3 cosine, batch 16, 256x256 crops, seed 5 unless the seed column says; scored at "
             "score >= 0.50, IoU >= 0.5.",
             "Command: `python benchmarks/detector_recipe_ablation.py --steps N [--variants ...] [--tag T] [--seed S]`", "",
             "Tag: rows measured together (one machine); compare rows within a tag.", "",
             "| variant | tag | seed | steps | train min | in-domain val F1 | udacity_site F1 | indonesia P | R | F1 | AP50 | R > 32 px | best F1 (thr) |",
             "|---|---|---|---|---|---|---|---|---|---|---|---|---|"]
    for key, r in results.items():
        s, ind = r["sets"], r["sets"]["indonesia"]
        lines.append(f"| {r['variant']} | {r.get('tag') or 'amx'} | {r.get('seed', 5)} | {r['steps']} | {r['train_min']} | {r['summary']['in_domain_val_f1']:.3f} | "
                     f"{s['udacity_site']['f1']:.3f} | {ind['precision']:.3f} | {ind['recall']:.3f} | **{ind['f1']:.3f}** | "
                     f"{ind['ap50']:.3f} | {ind['recall_by_height']['>32']:.3f} | {ind['best_threshold']['f1']:.3f} "
                     f"({ind['best_threshold']['threshold']:.2f}) |")
    path.write_text("\n".join(lines) + "\n")


if __name__ == "__main__":
    main()
