"""Identities on the labelled sequences: IDF1, ID switches and fragmentations (py-motmetrics,
through ``tlr eval pipeline``'s scoring) of the every-frame pipeline with the shipped detector:
the default, earlier releases' settings (0.4.0: no camera motion, the dark hold's texture
threshold 0.7, no minimum age; 0.5.0: a lost target resumed after two detections, not one), and
the default without the lost memory.

    python benchmarks/identity.py [--model ONNX --name SUFFIX]

Writes benchmarks/results/identity.{md,json} (identity_SUFFIX with --name).
"""

from __future__ import annotations

import dataclasses
import json
import sys
from pathlib import Path

sys.path.insert(0, str(Path(__file__).parent))
from _machine import add_candidate_args, candidate_config, candidate_detector, describe, pipeline_drive, results_suffix  # noqa: E402

from tlr.datasets import read_dataset  # noqa: E402
from tlr.eval.pipeline import evaluate_pipeline  # noqa: E402
from tlr.pipeline.config import PipelineConfig  # noqa: E402

ROOT = Path(__file__).resolve().parents[1]
SHARED = ROOT.parent / "shared" / "data"


def settings(base: PipelineConfig) -> dict[str, PipelineConfig]:
    """The default; 0.4.0's (no camera motion, the dark hold's texture at 0.7 and no minimum age;
    at 30 fps ``detect_hz`` changes nothing); 0.5.0's (a lost target resumed only after
    ``buffer.confirm_hits`` detections); the default without the lost memory."""
    return {
        "default": base,
        "0.4.0 (no camera motion, hold texture 0.7, no hold age)": dataclasses.replace(
            base, camera_motion=dataclasses.replace(base.camera_motion, enabled=False),
            dark_hold=dataclasses.replace(base.dark_hold, min_similarity=0.7, min_age_s=0.0)),
        "0.5.0 (a lost target resumed after 2 detections)": dataclasses.replace(
            base, lost=dataclasses.replace(base.lost, resume_hits=2)),
        "no lost memory": dataclasses.replace(base, lost=dataclasses.replace(base.lost, enabled=False)),
    }


def main() -> None:
    import argparse
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    add_candidate_args(ap)
    ap.add_argument("--default-only", action="store_true", help="only the default setting (a detector comparison)")
    args = ap.parse_args()
    seqs = []
    if (SHARED / "udacity_site").exists():
        seqs.append(("udacity_site", read_dataset(SHARED / "udacity_site" / "labels.csv"), SHARED / "udacity_site" / "frames"))
    for seed in (21, 22, 23, 24):
        folder = pipeline_drive(seed, 300)
        seqs.append((f"synthetic seed {seed}", read_dataset(folder / "labels.csv"), folder / "frames"))
    base = candidate_config(args)
    det = candidate_detector(base, args)
    rows = []
    for name, samples, frames in seqs:
        for setting, cfg in settings(base).items():
            if args.default_only and setting != "default":
                continue
            r = evaluate_pipeline(samples, frames, cfg, det)
            rows.append({"sequence": name, "setting": setting, **(r["identity"] or {}),
                         "precision": r["precision"], "recall": r["recall"], "state_accuracy": r["state_accuracy"]})
            print(rows[-1], flush=True)
    lines = ["# Identities: this release's settings against earlier ones' and without the lost memory "
             f"(every-frame, {'shipped detector' if args.model is None else args.model})", "",
             f"Machine: {describe()}", "Command: `python benchmarks/identity.py "
             + " ".join(sys.argv[1:]) + "`", "",
             "IDF1, ID switches, fragmentations: py-motmetrics on the labelled frames (IoU >= 0.5); udacity_site's "
             "labels carry no track ids, so only its precision and recall are shown.", "",
             "| sequence | setting | IDF1 | ID switches | fragmentations | lights | P | R | state acc. |",
             "|---|---|---|---|---|---|---|---|---|"]
    f = lambda v, p=3: "-" if v is None else (f"{v:.{p}f}" if isinstance(v, float) else str(v))
    for r in rows:
        lines.append(f"| {r['sequence']} | {r['setting']} | {f(r.get('idf1'))} | "
                     f"{f(r.get('id_switches'))} | {f(r.get('fragmentations'))} | {f(r.get('lights'))} | "
                     f"{r['precision']:.3f} | {r['recall']:.3f} | {f(r['state_accuracy'])} |")
    out = ROOT / "benchmarks" / "results"
    suffix = results_suffix(args)
    (out / f"identity{suffix}.md").write_text("\n".join(lines) + "\n")
    (out / f"identity{suffix}.json").write_text(json.dumps(rows, indent=1))
    print("\n".join(lines))


if __name__ == "__main__":
    main()
