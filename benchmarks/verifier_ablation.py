"""Light verifier variants at one equal budget, each trained by ``tlr.classifier.verifier_train``
on the same mined training set and scored with the shipped detector's candidates on the val
sets and the never-seen set (the measures of benchmarks/cross_domain.py, at the fused operating
point; it reproduces cross_domain.py's numbers for the same model).

    python benchmarks/verifier_ablation.py --name two-rounds --seed 1          # the shipped recipe
    python benchmarks/verifier_ablation.py --name one-round --seed 1 --set negatives.clean_threshold=null
    python benchmarks/verifier_ablation.py --name two-rounds --seed 1 --blur 0 0 \
        --checkpoint benchmarks/.cache/verifier_ablation/run_two-rounds_s1/verifier.pt   # without the low-pass

The training set (``prepare`` of configs/verifier.yaml: lights, the detector's false positives)
and the candidates (the detector at score >= 0.2 on each val image, with their crops) are
cached under benchmarks/.cache on first use (mining took about 10 min here). Measured on the
2-core AVX2 machine with one training thread and another job beside it: one round 12 min, two
rounds 19-21 min. ``--checkpoint`` scores a trained verifier.pt again (e.g. with another
``--blur``) without training, in under a minute. Appends one row to
benchmarks/results/verifier_ablation.{json,md}.
"""

from __future__ import annotations

import argparse
import json
import pickle
import sys
import time
from pathlib import Path

import numpy as np

sys.path.insert(0, str(Path(__file__).parent))
from _machine import describe  # noqa: E402

ROOT = Path(__file__).resolve().parents[1]
DATA = ROOT.parent / "shared" / "data"
CACHE = ROOT / "benchmarks" / ".cache" / "verifier_ablation"
SETS = (("dtld val", "dtld/labels.csv"), ("apollo val", "apollo/labels.csv"), ("indonesia", "indonesia/labels.csv"))


def _experiment(overrides):
    from tlr.classifier.config import VerifierExperiment
    from tlr.config import load_config

    return load_config(ROOT / "configs" / "verifier.yaml", VerifierExperiment, overrides)


def training_set(exp):
    """``prepare``'s (lights, background, certain) for the config's data, cached (the cleaning
    settings do not change it)."""
    from tlr.classifier.verifier_train import prepare

    path = CACHE / "patches.pkl"
    if not path.exists():
        CACHE.mkdir(parents=True, exist_ok=True)
        patches = prepare(exp, CACHE)
        with open(path, "wb") as f:
            pickle.dump(patches, f, protocol=4)
    with open(path, "rb") as f:
        return pickle.load(f)


def candidates(size: int, context: float) -> dict:
    """Per set, per image: labels, don't-care, the shipped detector's boxes at >= 0.2 (labels'
    pixels) with their scores and ``size`` crops (frame pixels, ``context``), and the scale from
    frame pixels to the detector's input (``net_scale``: the fusion weighs by size there)."""
    from tlr.classifier.crops import crops_batch
    from tlr.datasets import filter_split, read_dataset
    from tlr.detector.postprocess import Letterbox
    from tlr.detector.runtime import DetectorRuntime
    from tlr.io.files import read_image

    path = CACHE / f"candidates_{size}_{context:g}.pkl"
    if path.exists():
        with open(path, "rb") as f:
            out = pickle.load(f)
        if all("net_scale" in r for recs in out.values() for r in recs):
            return out
        # else written before the fusion by size (no net_scale): mined again
    CACHE.mkdir(parents=True, exist_ok=True)
    # every candidate, before any fusion (the runtime thins boxes inside boxes, one_box, after it)
    det = DetectorRuntime(threads=2, verifier="none", one_box=1.5)
    out = {}
    for name, labels in SETS:
        recs = []
        for s in filter_split(read_dataset(DATA / labels), "val"):
            frame = read_image(s.image)
            d = det.detect_only(frame, 0.2)
            f = s.width / frame.shape[1]
            recs.append({"gt": s.boxes, "dontcare": s.dontcare, "xyxy": d.xyxy * f, "frame_xyxy": d.xyxy,
                         "score": d.score, "crops": crops_batch(frame, d.xyxy.astype(np.float32), size, context),
                         "net_scale": Letterbox.fit(frame.shape[1], frame.shape[0], det.input_width,
                                                    det.input_height).scale})
        out[name] = recs
    with open(path, "wb") as f:
        pickle.dump(out, f, protocol=4)
    return out


def score(model, cands: dict, blur: tuple[float, float], threshold: float, fusion=None) -> dict:
    """P, R, F1 of the fused score (``fusion``: ``tlr.classifier.config.Fusion``, default the
    geometric mean) at ``threshold`` per set (and recall of lights over 32 px)."""
    from tlr.classifier.verifier import fuse, low_pass
    from tlr.classifier.verifier_train import crop_probability
    from tlr.eval.detection import match_image

    res = {}
    for name, recs in cands.items():
        tp = fp = fn = tp32 = fn32 = 0
        for r in recs:
            p = crop_probability(model, low_pass(r["crops"].copy(), r["frame_xyxy"], *blur))
            b = r["frame_xyxy"]
            fused = fuse(r["score"], p, np.maximum(b[:, 2] - b[:, 0], b[:, 3] - b[:, 1]) * r["net_scale"], fusion)
            keep = fused >= threshold
            m = match_image(r["xyxy"][keep], fused[keep], r["gt"], r["dontcare"])
            tp += len(m.tp_pred); fp += len(m.fp); fn += len(m.fn_gt)
            h = r["gt"][:, 3] - r["gt"][:, 1] if len(r["gt"]) else np.zeros(0)
            tp32 += int(np.sum(h[m.tp_gt] >= 32)); fn32 += int(np.sum(h[m.fn_gt] >= 32))   # cross_domain.py's "> 32" bucket
        p_, r_ = tp / max(1, tp + fp), tp / max(1, tp + fn)
        res[name] = {"precision": p_, "recall": r_, "f1": 2 * p_ * r_ / max(1e-12, p_ + r_),
                     "recall_over_32": tp32 / max(1, tp32 + fn32)}
    return res


def write_table(rows: list[dict], path: Path) -> list[str]:
    lines = ["# Light verifier variants", "", "Command: `python benchmarks/verifier_ablation.py --name NAME --seed S "
             "[--set KEY=VALUE ...] [--blur MIN_PX SIGMA] [--checkpoint PT]` (one row per run); the shipped detector's "
             "candidates, fused score (detector^w x verifier^(1-w); fusion: w for small boxes, w for big ones, "
             "from and to px at the detector's input scale; 0.5 throughout is sqrt(detector x verifier)) at the "
             "config's operating point.", "",
             "| variant | seed | verifier | overrides | run-time blur (px, sigma) | fusion | background dropped | DTLD val F1 | "
             "Apollo val F1 | indonesia P / R / F1 | indonesia R > 32 px |", "|---|---|---|---|---|---|---|---|---|---|---|"]
    for r in rows:
        x = r["results"]
        i = x["indonesia"]
        lines.append(f"| {r['name']} | {r['seed']} | {('`' + r['checkpoint'] + '`') if r['checkpoint'] else 'trained by this run'} | "
                     f"{' '.join(r['set']) or '-'} | {r['blur'][0]:g}, {r['blur'][1]:g} | "
                     f"{', '.join(f'{v:.3g}' for v in r.get('fusion', (0.5, 0.5, 32, 128)))} | "
                     f"{r['background_dropped']} | {x['dtld val']['f1']:.3f} | {x['apollo val']['f1']:.3f} | "
                     f"{i['precision']:.3f} / {i['recall']:.3f} / **{i['f1']:.3f}** | {i['recall_over_32']:.3f} |")
    path.write_text("\n".join(lines) + "\n")
    return lines


def main() -> None:
    import torch

    from tlr.classifier.verifier_train import load_checkpoint, train

    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("--name", required=True, help="the variant's name in the table")
    ap.add_argument("--seed", type=int, default=0)
    ap.add_argument("--set", nargs="*", default=[], metavar="KEY=VALUE", help="overrides of configs/verifier.yaml")
    ap.add_argument("--blur", type=float, nargs=2, default=None, metavar=("MIN_PX", "SIGMA"),
                    help="run-time blur of big boxes' crops (default: the config's blur_min_px, blur_sigma)")
    ap.add_argument("--checkpoint", default=None, help="score this verifier.pt instead of training")
    args = ap.parse_args()
    exp = _experiment([f"train.seed={args.seed}", f"train.out={CACHE / ('run_' + args.name + f'_s{args.seed}')}"]
                      + args.set)
    blur = tuple(args.blur) if args.blur else (exp.blur_min_px, exp.blur_sigma)
    start = time.time()
    if args.checkpoint:
        model, _, ck = load_checkpoint(args.checkpoint)
    else:
        torch.set_num_threads(exp.train.threads)
        model, _, ck = load_checkpoint(train(exp, patches=training_set(exp)))
    f = exp.fusion
    res = score(model, candidates(exp.data.size, exp.data.context), blur, exp.operating_point, f)
    row = {"name": args.name, "seed": args.seed, "set": args.set, "blur": list(blur),
           "fusion": [f.weight, f.weight_big, f.from_px, f.to_px], "checkpoint": args.checkpoint,
           "background_dropped": ck["train_boxes"].get("background_dropped", 0), "results": res,
           "minutes": round((time.time() - start) / 60, 1), "machine": describe(), "date": time.strftime("%Y-%m-%d")}
    out = ROOT / "benchmarks" / "results" / "verifier_ablation.json"
    rows = json.loads(out.read_text()) if out.exists() else []
    rows.append(row)
    out.write_text(json.dumps(rows, indent=1))
    lines = write_table(rows, out.with_suffix(".md"))
    print("\n".join(lines[-1:]))


if __name__ == "__main__":
    main()
