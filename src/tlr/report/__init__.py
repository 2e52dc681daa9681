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
#: the paper's Table 4 (its test set, Titan Xp): precision, recall, FPS
PAPER_TABLE4 = {"ours": (0.853, 0.842, 17.92), "mf": (0.845, 0.838, 15.75), "br": (0.878, 0.803, 16.08),
                "mu": (0.866, 0.748, 18.98), "mfbr": (0.894, 0.829, 12.94)}
SOURCES = {"ablation": "detector_ablation.json", "cross_domain": "cross_domain_shipped.json", "pipeline": "pipeline.json", "tracking": "tracking_table5.json",
           "speed": "detector_speed_pyramid.json", "flashing": "flashing.json", "fleet": "fleet.json"}
COMMANDS = {"ablation": "python benchmarks/detector_ablation.py",
            "cross_domain": "python benchmarks/cross_domain.py --name shipped", "pipeline": "python benchmarks/pipeline_speed.py",
            "tracking": "python benchmarks/tracking_table5.py",
            "speed": "python benchmarks/detector_speed.py --pyramid 0.375 --name pyramid",
            "flashing": "python benchmarks/flashing.py", "fleet": "python benchmarks/fleet.py"}


#: what ``--rerun`` runs (from a source checkout), cheapest first, with its cost measured here
#: (minutes, 2-core CPU); the detector ablation (about 2 h of training) is never re-run by the report
RERUN = (("cross_domain", ["benchmarks/cross_domain.py", "--name", "shipped"], 4),
         ("speed", ["benchmarks/detector_speed.py", "--pyramid", "0.375", "--name", "pyramid"], 3),
         ("tracking", ["benchmarks/tracking_table5.py"], 6),
         ("pipeline", ["benchmarks/pipeline_speed.py"], 15),
         ("flashing", ["benchmarks/flashing.py"], 12))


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


def _src(key: str) -> dict:
    return {"key": key, "source": SOURCES[key], "command": COMMANDS[key]}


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
        figs.append({"title": "Precision-recall per data set", "png": _png(fig), **_src("cross_domain"), "stamp": stamp})
        fig, ax = plt.subplots(figsize=(5.5, 3.5))
        buckets = ("<16", "16-32", ">32")
        for k, row in enumerate(cd["sets"]):
            vals = [row["recall_by_height"].get(b) or 0.0 for b in buckets]
            ax.bar([x + 0.2 * k for x in range(3)], vals, width=0.2, label=row["set"])
        ax.set_xticks([x + 0.3 for x in range(3)], [f"{b} px" for b in buckets]), ax.set_ylim(0, 1), ax.set_ylabel("recall")
        ax.legend(fontsize=7), ax.set_title("Recall by box height", fontsize=9)
        figs.append({"title": "Recall by box height", "png": _png(fig), **_src("cross_domain"), "stamp": stamp})
    ab = data.get("ablation")
    if ab and ab.get("rows"):
        import numpy as np

        names = list(ab["rows"])
        x = np.arange(len(names))
        fig, ax = plt.subplots(figsize=(7, 3.2))
        ax.bar(x - 0.2, [ab["rows"][n]["val"]["f1"] for n in names], 0.4, label="in-domain val")
        ax.bar(x + 0.2, [ab["rows"][n]["cross"]["f1"] for n in names], 0.4, label="cross-domain (left out)")
        ax.set_xticks(x, names, fontsize=7, rotation=20), ax.set_ylabel("F1"), ax.set_ylim(0, 1), ax.grid(axis="y", alpha=0.3)
        ax.legend(fontsize=7), ax.set_title("Detector ablation at one equal budget (Tables 3/4)", fontsize=9)
        figs.append({"title": "Detector ablation", "png": _png(fig), **_src("ablation"), "stamp": stamp})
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
        figs.append({"title": "Tracker success and precision plots", "png": _png(fig), **_src("tracking"), "stamp": stamp})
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
        figs.append({"title": "Per-thread timing", "png": _png(fig), **_src("pipeline"), "stamp": stamp})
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
            figs.append({"title": "State confusion matrix", "png": _png(fig), **_src("pipeline"), "stamp": stamp})
    sp = data.get("speed")
    if sp:
        fig, ax = plt.subplots(figsize=(5.5, 3))
        rows = sp["rows"]
        ax.barh([f"{r['backend']} ({r['threads']} thr)" for r in rows], [r["fps"] for r in rows])
        ax.set_xlabel("frames/s, whole detect call, 1280x720"), ax.set_title("Speed by backend", fontsize=9)
        ax.tick_params(axis="y", labelsize=7)
        figs.append({"title": "Detector speed by backend", "png": _png(fig), **_src("speed"), "stamp": stamp})
    return figs


def _strips(model: Path, frames: list[str], stamp: dict) -> list[dict]:
    """Annotated crops of real labelled images (TP, misses, FP, state errors), one picture per set,
    embedded in the page and also written beside it (``strip_<set>.png``) for the Markdown twin."""
    import cv2

    from tlr.detector.runtime import DetectorRuntime
    from tlr.report.strips import collect_cases, frame_sets, strip_image

    det = DetectorRuntime(model, threads=2)
    figs = []
    for name, samples in frame_sets(frames):
        if not samples:
            raise TlrError(f"--frames: no images in {name}")
        cases = collect_cases(det, samples)
        img = strip_image(cases, f"{name}: detector at score >= {det.score_threshold:.2f} "
                                 f"(white: labelled; colour: detected, in its state's colour)")
        ok, png = cv2.imencode(".png", img)
        figs.append({"title": f"Annotated frames, {name}", "png": base64.b64encode(png.tobytes()).decode("ascii"),
                     "file": f"strip_{name.replace(' ', '_')}.png", "bytes": png.tobytes(), "source": ", ".join(f for f in frames if name.split()[0] in f),
                     "command": "tlr report --frames " + " ".join(frames), "stamp": stamp,
                     "counts": {k: len(v) for k, v in cases.items()}})
    return figs


def rerun_benchmarks(results: Path, minutes: float, log=print) -> list[str]:
    """Re-run the benchmarks behind the page (from a source checkout), cheapest first, starting
    one only while its measured cost fits in what is left of ``minutes``; each is also killed at
    the limit. Returns the results keys that were refreshed."""
    import subprocess
    import sys

    root = results.resolve().parent.parent
    if not (root / "benchmarks" / "cross_domain.py").is_file():
        raise TlrError(f"--rerun needs a source checkout: no benchmarks/ beside {results}")
    t0, done = time.time(), []
    for key, cmd, cost in RERUN:
        left = minutes - (time.time() - t0) / 60
        if cost > left:
            log(f"rerun: {key} skipped (about {cost} min, {left:.0f} min left); its results file is kept")
            continue
        log(f"rerun: python {' '.join(cmd)}")
        try:
            r = subprocess.run([sys.executable, *cmd], cwd=root, capture_output=True, text=True, timeout=left * 60)
        except subprocess.TimeoutExpired:
            log(f"rerun: {key} stopped at the time limit; its results file is kept")
            continue
        if r.returncode:
            tail = (r.stderr.strip().splitlines() or ["no output"])[-1]
            log(f"rerun: {key} failed ({tail}); its results file is kept")
            continue
        done.append(key)
    return done


def build_report(out: str | Path, results: str | Path, model: str | Path, *, frames: list[str] | None = None,
                 rerun_minutes: float = 0.0, log=print) -> list[Path]:
    """Write ``out/report.html`` and ``out/report.md`` from the results files in ``results``;
    ``frames``: label files (``LABELS[:SPLIT]``) whose images give the annotated strips;
    ``rerun_minutes``: first re-run the benchmarks that fit in that time."""
    import jinja2

    results, out, model = Path(results), Path(out), Path(model)
    if not results.is_dir():
        raise TlrError(f"results folder not found: {results}")
    for f in frames or []:
        if not Path(f.rsplit(":", 1)[0] if ":" in Path(f).name else f).is_file():
            raise TlrError(f"--frames: label file not found: {f}")
    if rerun_minutes > 0:
        rerun_benchmarks(results, rerun_minutes, log)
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
    from tlr.machine import describe

    strips = _strips(model, frames, {**stamp, "machine": describe()}) if frames else []
    figures = _figures(data, stamp)
    for f in figures:   # each figure names the machine its numbers were measured on
        f["stamp"] = {**stamp, "machine": data[f["key"]].get("machine", machine)}
    machines = sorted({d["machine"] for d in data.values() if d and d.get("machine")})
    speed = None
    if data.get("speed"):   # the shipped configuration (with the pyramid) where it was timed
        rows = data["speed"]["rows"]
        speed = max([r for r in rows if "pyramid" in r["backend"]] or rows, key=lambda r: r["fps"])
    ctx = {"stamp": stamp, "machines": machines, "speed_headline": speed, "paper": PAPER, "paper_table4": PAPER_TABLE4, "data": data, "missing": missing, "commands": COMMANDS, "sources": SOURCES,
           "figures": figures, "strips": strips}
    env = jinja2.Environment(loader=jinja2.FileSystemLoader(TEMPLATES), autoescape=jinja2.select_autoescape(["html"]),
                             undefined=jinja2.StrictUndefined, trim_blocks=True, lstrip_blocks=True)
    env.filters["f3"] = lambda v: "-" if v is None else f"{v:.3f}"
    env.filters["f1"] = lambda v: "-" if v is None else f"{v:.1f}"
    out.mkdir(parents=True, exist_ok=True)
    from tlr.io.files import write_text

    written = []
    pages = {}
    for template, name in (("report.html.j2", "report.html"), ("report.md.j2", "report.md")):
        try:
            pages[name] = env.get_template(template).render(**ctx)
        except jinja2.UndefinedError as e:   # a results file of another shape than its benchmark writes
            raise TlrError(f"{results}: a results file lacks what the page needs ({e})") from None
    for name, text in pages.items():
        write_text(out / name, text)
        written.append(out / name)
    for f in strips:   # beside the page, for the Markdown twin
        (out / f["file"]).write_bytes(f["bytes"])
        written.append(out / f["file"])
    return written
