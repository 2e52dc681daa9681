"""Identities on the labelled sequences: IDF1, ID switches and fragmentations (py-motmetrics,
through ``tlr eval pipeline``'s scoring) of the every-frame pipeline with the shipped detector:
the default (lost-target memory carried by the camera's motion), the lost memory without the
camera's motion, and no lost memory.

    python benchmarks/identity.py

Writes benchmarks/results/identity.{md,json}.
"""

from __future__ import annotations

import dataclasses
import json
import sys
from pathlib import Path

sys.path.insert(0, str(Path(__file__).parent))
from _machine import describe, pipeline_drive  # noqa: E402

from tlr.datasets import read_dataset  # noqa: E402
from tlr.eval.pipeline import evaluate_pipeline  # noqa: E402
from tlr.pipeline.config import PipelineConfig  # noqa: E402
from tlr.pipeline.run import make_detector  # noqa: E402

ROOT = Path(__file__).resolve().parents[1]
SHARED = ROOT.parent / "shared" / "data"


def main() -> None:
    seqs = []
    if (SHARED / "udacity_site").exists():
        seqs.append(("udacity_site", read_dataset(SHARED / "udacity_site" / "labels.csv"), SHARED / "udacity_site" / "frames"))
    for seed in (21, 22, 23, 24):
        folder = pipeline_drive(seed, 300)
        seqs.append((f"synthetic seed {seed}", read_dataset(folder / "labels.csv"), folder / "frames"))
    base = PipelineConfig()
    det = make_detector(base)
    rows = []
    for name, samples, frames in seqs:
        for lost, motion in ((True, True), (True, False), (False, True)):
            cfg = dataclasses.replace(base, lost=dataclasses.replace(base.lost, enabled=lost),
                                      camera_motion=dataclasses.replace(base.camera_motion, enabled=motion))
            r = evaluate_pipeline(samples, frames, cfg, det)
            rows.append({"sequence": name, "lost_memory": lost, "camera_motion": motion, **(r["identity"] or {}),
                         "precision": r["precision"], "recall": r["recall"], "state_accuracy": r["state_accuracy"]})
            print(rows[-1], flush=True)
    lines = ["# Identities: the lost-target memory and the camera's motion on and off (every-frame, shipped detector)", "",
             f"Machine: {describe()}", "Command: `python benchmarks/identity.py`", "",
             "IDF1, ID switches, fragmentations: py-motmetrics on the labelled frames (IoU >= 0.5); udacity_site's "
             "labels carry no track ids, so only its precision and recall are shown.", "",
             "| sequence | lost memory | camera motion | IDF1 | ID switches | fragmentations | lights | P | R | state acc. |",
             "|---|---|---|---|---|---|---|---|---|---|"]
    f = lambda v, p=3: "-" if v is None else (f"{v:.{p}f}" if isinstance(v, float) else str(v))
    for r in rows:
        lines.append(f"| {r['sequence']} | {'on' if r['lost_memory'] else 'off'} | {'on' if r['camera_motion'] else 'off'} | "
                     f"{f(r.get('idf1'))} | "
                     f"{f(r.get('id_switches'))} | {f(r.get('fragmentations'))} | {f(r.get('lights'))} | "
                     f"{r['precision']:.3f} | {r['recall']:.3f} | {f(r['state_accuracy'])} |")
    out = ROOT / "benchmarks" / "results"
    (out / "identity.md").write_text("\n".join(lines) + "\n")
    (out / "identity.json").write_text(json.dumps(rows, indent=1))
    print("\n".join(lines))


if __name__ == "__main__":
    main()
