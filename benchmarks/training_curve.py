"""Plot a training run's loss and validation metrics from its log.jsonl; several logs (a
training, then a fine-tuning that started from its checkpoint) are drawn one after the other.

    python benchmarks/training_curve.py runs/detector/log.jsonl runs/detector_ft/log.jsonl \
        --out src/tlr/models/training_curve.png
"""

from __future__ import annotations

import argparse
import json
from pathlib import Path

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt  # noqa: E402


def main():
    ap = argparse.ArgumentParser()
    ap.add_argument("logs", nargs="+")
    ap.add_argument("--out", required=True)
    args = ap.parse_args()
    rows, starts, offset, minutes = [], [], 0, 0.0
    for log in args.logs:
        part = [json.loads(l) for l in Path(log).read_text().splitlines() if l.strip()]
        for r in part:
            if "step" in r:
                r["step"] += offset
        rows += part
        starts.append(offset)
        offset = max(r["step"] for r in part if "step" in r)
        minutes += sum(r["train_time_s"] for r in part if r.get("done")) / 60
    train = [r for r in rows if "loss" in r]
    val = [r for r in rows if "val" in r]
    fig, (a, b) = plt.subplots(1, 2, figsize=(10, 3.8), dpi=110)
    a.plot([r["step"] for r in train], [r["loss"] for r in train], lw=0.6, alpha=0.5, label="total")
    for k in ("obj", "box", "cls"):
        a.plot([r["step"] for r in train], [r[k] for r in train], lw=0.6, label=k)
    a.set_xlabel("step"); a.set_ylabel("loss"); a.set_title("training loss"); a.legend(); a.grid(alpha=0.3)
    for k in ("f1", "precision", "recall", "ap50", "state_accuracy"):
        b.plot([r["step"] for r in val], [r["val"][k] for r in val], marker="o", label=k)
    small = [r["val"]["recall_by_height"].get("<16") for r in val]
    b.plot([r["step"] for r in val], [s if s is not None else float("nan") for s in small], marker="s", ls="--", label="recall < 16 px")
    b.set_xlabel("step"); b.set_ylim(0, 1); b.set_title("val (DTLD Duesseldorf+Kassel, Apollo 80-99)")
    b.legend(fontsize=8); b.grid(alpha=0.3)
    for x in starts[1:]:
        for ax in (a, b):
            ax.axvline(x, color="k", lw=0.8, ls=":")
        b.text(x, 0.03, " fine-tuning", fontsize=8)
    if minutes:
        fig.suptitle(f"training wall time {minutes:.0f} min on this CPU", fontsize=9)
    fig.tight_layout()
    fig.savefig(args.out)
    print(f"wrote {args.out}")


if __name__ == "__main__":
    main()
