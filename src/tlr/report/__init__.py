"""``tlr report``: one self-contained HTML page (figures embedded, nothing fetched to view it)
and its Markdown twin, built with Jinja2 and matplotlib from the results files the benchmarks
wrote (``benchmarks/results/*.json``); every number on the page is read from those files, and
every figure states the machine, the date, the model file's hash and the command that made its
numbers. A results file that is missing leaves its section out and is listed as missing.
"""

from __future__ import annotations

import base64
import hashlib
import io
import json
import time
from pathlib import Path

from tlr.errors import TlrError

TEMPLATES = Path(__file__).with_name("templates")
# the paper's own numbers (method.md), beside ours
PAPER = {"detector_f1": 0.847, "detector_p": 0.853, "detector_r": 0.842, "detector_fps": 17.9,
         "tracker_iou": 0.567, "tracker_fps": 52.5, "system_p": 0.962, "system_r": 0.909, "system_fps": 21.4}
SOURCES = {"cross_domain": "cross_domain_shipped.json", "pipeline": "pipeline.json", "tracking": "tracking_table5.json",
           "speed": "detector_speed_pyramid.json", "flashing": "flashing.json", "fleet": "fleet.json"}
COMMANDS = {"cross_domain": "python benchmarks/cross_domain.py --name shipped", "pipeline": "python benchmarks/pipeline_speed.py",
            "tracking": "python benchmarks/tracking_table5.py",
            "speed": "python benchmarks/detector_speed.py --pyramid 0.375 --name pyramid",
            "flashing": "python benchmarks/flashing.py", "fleet": "python benchmarks/fleet.py"}


def _sha(path: Path) -> str:
    h = hashlib.sha256()
    with open(path, "rb") as f:
        for block in iter(lambda: f.read(1 << 20), b""):
            h.update(block)
    return h.hexdigest()[:12]


def _png(fig) -> str:
    buf = io.BytesIO()
    fig.savefig(buf, format="png", dpi=100, bbox_inches="tight")
    import matplotlib.pyplot as plt

    plt.close(fig)
    return base64.b64encode(buf.getvalue()).decode("ascii")


def _figures(data: dict, stamp: str) -> list[dict]:
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    figs = []
    cd = data.get("cross_domain")
    if cd:
        fig, ax = plt.subplots(figsize=(5.5, 4))
        for row in cd["sets"]:
            sw = row["threshold_sweep"]
            ax.plot([p["recall"] for p in sw], [p["precision"] for p in sw], marker=".", label=f"{row['set']} ({row['kind']})")
        ax.set_xlabel("recall"), ax.set_ylabel("precision"), ax.set_xlim(0, 1), ax.set_ylim(0, 1), ax.grid(alpha=0.3)
        ax.legend(fontsize=7)
        ax.set_title("Detector precision-recall (score thresholds 0.1-0.9)", fontsize=9)
        figs.append({"title": "Precision-recall per data set", "png": _png(fig), "source": "cross_domain", "stamp": stamp})
        fig, ax = plt.subplots(figsize=(5.5, 3.5))
        buckets = ("<16", "16-32", ">32")
        for k, row in enumerate(cd["sets"]):
            vals = [row["recall_by_height"].get(b) or 0.0 for b in buckets]
            ax.bar([x + 0.2 * k for x in range(3)], vals, width=0.2, label=row["set"])
        ax.set_xticks([x + 0.3 for x in range(3)], [f"{b} px" for b in buckets]), ax.set_ylim(0, 1), ax.set_ylabel("recall")
        ax.legend(fontsize=7), ax.set_title("Recall by box height", fontsize=9)
        figs.append({"title": "Recall by box height", "png": _png(fig), "source": "cross_domain", "stamp": stamp})
    tr = data.get("tracking")
    if tr:
        fig, axes = plt.subplots(1, 2, figsize=(9, 3.5))
        seq = next(iter(tr["results"]))
        for name, r in tr["results"][seq].items():
            axes[0].plot(r["success_curve"]["thresholds"], r["success_curve"]["success"], label=name)
            axes[1].plot(r["precision_curve"]["thresholds_px"], r["precision_curve"]["precision"], label=name)
        axes[0].set_xlabel("IoU threshold"), axes[0].set_ylabel("success rate"), axes[0].set_title(f"Success, {seq}", fontsize=9)
        axes[1].set_xlabel("centre error threshold (px)"), axes[1].set_ylabel("precision"), axes[1].set_title(f"Precision, {seq}", fontsize=9)
        axes[0].legend(fontsize=6)
        figs.append({"title": "Tracker success and precision plots", "png": _png(fig), "source": "tracking", "stamp": stamp})
    pl = data.get("pipeline")
    if pl:
        seq = next(iter(pl["results"]))
        modes = pl["results"][seq]
        fig, ax = plt.subplots(figsize=(5.5, 3.2))
        names = list(modes)
        for k, thread in enumerate(("reading", "detection", "tracking")):
            ax.bar([x + 0.25 * k for x in range(len(names))], [modes[m]["thread_ms_per_item"].get(thread, 0) for m in names],
                   width=0.25, label=thread)
        ax.set_xticks([x + 0.25 for x in range(len(names))], names, fontsize=7), ax.set_ylabel("ms per item")
        ax.legend(fontsize=7), ax.set_title(f"Per-thread time, {seq}", fontsize=9)
        figs.append({"title": "Per-thread timing", "png": _png(fig), "source": "pipeline", "stamp": stamp})
        conf = modes.get("every-frame", {}).get("state_confusion")
        if conf:
            import numpy as np

            m = np.asarray(conf["counts"], float)
            fig, ax = plt.subplots(figsize=(4, 3.5))
            ax.imshow(m, cmap="Blues")
            for (i, j), v in np.ndenumerate(m):
                ax.text(j, i, f"{int(v)}", ha="center", va="center", fontsize=7)
            ax.set_xticks(range(m.shape[1]), conf["cols_predicted"], fontsize=7, rotation=45)
            ax.set_yticks(range(m.shape[0]), conf["rows_true"], fontsize=7)
            ax.set_xlabel("reported"), ax.set_ylabel("true"), ax.set_title(f"State confusion, {seq}, every-frame", fontsize=9)
            figs.append({"title": "State confusion matrix", "png": _png(fig), "source": "pipeline", "stamp": stamp})
    sp = data.get("speed")
    if sp:
        fig, ax = plt.subplots(figsize=(5.5, 3))
        rows = sp["rows"]
        ax.barh([f"{r['backend']} ({r['threads']} thr)" for r in rows], [r["fps"] for r in rows])
        ax.set_xlabel("frames/s, whole detect call, 1280x720"), ax.set_title("Speed by backend", fontsize=9)
        ax.tick_params(axis="y", labelsize=7)
        figs.append({"title": "Detector speed by backend", "png": _png(fig), "source": "speed", "stamp": stamp})
    return figs


def build_report(out: str | Path, results: str | Path, model: str | Path) -> list[Path]:
    """Write ``out/report.html`` and ``out/report.md`` from the results files in ``results``."""
    import jinja2

    results, out, model = Path(results), Path(out), Path(model)
    if not results.is_dir():
        raise TlrError(f"results folder not found: {results}")
    data, missing = dict.fromkeys(SOURCES), []   # a missing file's section is left out
    for key, name in SOURCES.items():
        p = results / name
        if p.is_file():
            try:
                data[key] = json.loads(p.read_text(encoding="utf-8"))
            except ValueError:
                raise TlrError(f"{p}: not valid JSON") from None
        else:
            missing.append(name)
    if not any(data.values()):
        raise TlrError(f"{results}: none of the results files ({', '.join(SOURCES.values())}); run the benchmarks first")
    machine = next((d["machine"] for d in data.values() if d and d.get("machine")), "unknown")
    stamp = {"machine": machine, "date": time.strftime("%Y-%m-%d"), "model": model.name,
             "model_sha": _sha(model) if model.is_file() else "missing"}
    ctx = {"stamp": stamp, "paper": PAPER, "data": data, "missing": missing, "commands": COMMANDS, "sources": SOURCES,
           "figures": _figures(data, stamp)}
    env = jinja2.Environment(loader=jinja2.FileSystemLoader(TEMPLATES), autoescape=jinja2.select_autoescape(["html"]),
                             undefined=jinja2.StrictUndefined, trim_blocks=True, lstrip_blocks=True)
    env.filters["f3"] = lambda v: "-" if v is None else f"{v:.3f}"
    env.filters["f1"] = lambda v: "-" if v is None else f"{v:.1f}"
    out.mkdir(parents=True, exist_ok=True)
    from tlr.io.files import write_text

    written = []
    for template, name in (("report.html.j2", "report.html"), ("report.md.j2", "report.md")):
        write_text(out / name, env.get_template(template).render(**ctx))
        written.append(out / name)
    return written
