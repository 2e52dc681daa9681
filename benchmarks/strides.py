"""Collect the output-stride ablation: two equal short trainings (configs/ablation_strides_*.yaml,
1200 steps each) of the shipped network with strides 8/16/32 and 4/8/16, validated by the training
loop on the val splits at score 0.45.

    tlr train --config configs/ablation_strides_8_16_32.yaml
    tlr train --config configs/ablation_strides_4_8_16.yaml
    python benchmarks/strides.py
"""

import json
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]


def main():
    lines = ["# Output strides at an equal short budget", "",
             "Two trainings of the shipped network (width 0.5, 1024x576, same data, seed and schedule; 1200 steps, "
             "about a seventh of the shipped model's) differing only in output strides; last-step EMA weights "
             "validated on DTLD Duesseldorf + Kassel and Apollo 80-99 at score 0.45.", "",
             "Commands: `tlr train --config configs/ablation_strides_8_16_32.yaml`, "
             "`tlr train --config configs/ablation_strides_4_8_16.yaml`, `python benchmarks/strides.py`", "",
             "| strides | F1 | precision | recall | AP50 | recall < 16 px | 16-32 px | > 32 px | train time (min) |",
             "|---|---|---|---|---|---|---|---|---|"]
    rows = {}
    for name in ("8_16_32", "4_8_16"):
        log = ROOT / "runs" / f"strides_{name}" / "log.jsonl"
        if not log.exists():
            continue
        recs = [json.loads(l) for l in log.read_text().splitlines()]
        val = [r for r in recs if "val" in r][-1]["val"]
        done = [r for r in recs if r.get("done")]
        t = done[-1]["train_time_s"] / 60 if done else float("nan")
        h = val["recall_by_height"]
        rows[name] = {**val, "train_time_min": t}
        lines.append(f"| {name.replace('_', '/')} | {val['f1']:.3f} | {val['precision']:.3f} | {val['recall']:.3f} | "
                     f"{val['ap50']:.3f} | {h['<16']:.3f} | {h['16-32']:.3f} | {h['>32']:.3f} | {t:.1f} |")
    out = ROOT / "benchmarks" / "results"
    (out / "strides.md").write_text("\n".join(lines) + "\n")
    (out / "strides.json").write_text(json.dumps(rows, indent=1))
    print("\n".join(lines))


if __name__ == "__main__":
    main()
