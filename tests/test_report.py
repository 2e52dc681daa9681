"""`tlr report`: the page's numbers are the results files' numbers."""

import json
from pathlib import Path
import re
import subprocess
import sys

import pytest

from tlr.detector.runtime import DEFAULT_MODEL, DetectorRuntime
from tlr.eval.detection import evaluate_detector

pytest.importorskip("jinja2")
pytest.importorskip("matplotlib")
pytestmark = pytest.mark.skipif(not DEFAULT_MODEL.exists(), reason="no shipped model")


def test_report_shows_the_numbers_of_a_tiny_run(tmp_path):
    from tlr.datasets import read_dataset
    from tlr.synth.generator import SynthConfig, write_synth

    write_synth(SynthConfig(mode="stills", frames=4, seed=11), tmp_path / "stills")
    samples = read_dataset(tmp_path / "stills" / "labels.csv")
    det = DetectorRuntime()
    r = evaluate_detector(lambda im: det(im, score_threshold=0.05), samples, score_threshold=det.score_threshold)
    row = {"set": "tiny", "kind": "in-domain val", "images": len(samples), "lights": r["tp"] + r["fn"],
           **{k: r[k] for k in ("precision", "recall", "f1", "ap50", "state_accuracy")},
           "recall_by_height": r["recall_by_height"], "threshold_sweep": r["threshold_sweep"]}
    results = tmp_path / "results"
    results.mkdir()
    (results / "cross_domain_shipped.json").write_text(json.dumps({
        "machine": "test machine", "score_threshold": det.score_threshold, "sets": [row],
        "summary": {"in_domain_val_f1": r["f1"], "never_seen_f1": None}}))
    out = tmp_path / "report"
    p = subprocess.run([sys.executable, "-m", "tlr.cli", "report", "--out", str(out), "--results", str(results),
                        "--no-frames"], capture_output=True, text=True, timeout=300)
    assert p.returncode == 0, p.stderr
    html = (out / "report.html").read_text()
    md = (out / "report.md").read_text()
    cells = [f"{r[k]:.3f}" for k in ("precision", "recall", "f1", "ap50")]
    assert f"<td>tiny</td><td>in-domain val</td><td>{len(samples)}</td><td>{r['tp'] + r['fn']}</td><td>" + \
        "</td><td>".join(cells) in html
    assert "| tiny | in-domain val | " + f"{len(samples)} | {r['tp'] + r['fn']} | " + " | ".join(cells) in md
    assert "test machine" in html and "pipeline.json" in html          # the missing files are named
    images = re.findall(r'src="data:image/png;base64,([A-Za-z0-9+/=]+)"', html)
    assert len(images) == 2 and all(len(i) > 1000 for i in images)    # PR curve and recall by height, embedded
    assert "http://" not in html and "https://" not in html              # nothing to fetch to view it


def test_report_without_results_is_one_line(tmp_path):
    p = subprocess.run([sys.executable, "-m", "tlr.cli", "report", "--out", str(tmp_path / "r"), "--results",
                        str(tmp_path), "--no-frames"], capture_output=True, text=True, timeout=120)
    assert p.returncode != 0 and len(p.stderr.strip().splitlines()) == 1 and "run the benchmarks first" in p.stderr


def test_report_of_this_repositorys_results_shows_their_numbers(tmp_path):
    """The committed benchmark results: the whole-system table's cells, IDF1 and the paper's
    t-test come out as the results file has them, and every figure is embedded."""
    from pathlib import Path

    from tlr.report import build_report

    results = Path(__file__).resolve().parents[1] / "benchmarks" / "results"
    if not (results / "pipeline.json").is_file():
        pytest.skip("no committed pipeline results")
    build_report(tmp_path, results, DEFAULT_MODEL)
    html = (tmp_path / "report.html").read_text()
    data = json.loads((results / "pipeline.json").read_text())
    for seq, modes in data["results"].items():
        r = modes["every-frame"]
        cells = f"<td>{r['precision']:.3f}</td><td>{r['recall']:.3f}</td><td>{r['f1']:.3f}</td><td>{r['state_accuracy']:.3f}</td>"
        ident = r.get("identity")
        cells += f"<td>{ident['idf1']:.3f}</td><td>{ident['id_switches']}</td>" if ident else "<td>-</td><td>-</td>"
        assert f"<td>{seq}</td><td>every-frame</td>" in html and cells in html, seq
    t = data["t_tests"]["precision"]
    assert f"<td>precision</td><td>{t['mean']:.3f}</td><td>{t['mu0']:.3f}</td>" in html
    assert len(re.findall(r'src="data:image/png;base64,', html)) >= 5


def _samples(tmp_path, n=4):
    """Four labelled 320x240 images with one light each (a bright red lamp on a dark housing)."""
    import cv2
    import numpy as np

    from tlr.datasets.sample import Sample
    from tlr.types import LightState

    out = []
    for k in range(n):
        img = np.full((240, 320, 3), 180, np.uint8)
        cv2.rectangle(img, (150, 80), (170, 140), (30, 30, 30), -1)
        cv2.circle(img, (160, 90), 7, (0, 0, 255), -1)
        path = tmp_path / f"im{k}.png"
        cv2.imwrite(str(path), img)
        out.append(Sample(path, 320, 240, boxes=np.array([[150, 80, 170, 140]], np.float32),
                          states=np.array([int(LightState.RED)], np.int8)))
    return out


def test_strips_sort_each_case_into_its_kind(tmp_path):
    """A scripted detector: image 0 right, image 1 nothing, image 2 a box elsewhere, image 3 the
    right box with the wrong state: one case of each kind, each where it belongs."""
    import numpy as np

    from tlr.report.strips import collect_cases, strip_image
    from tlr.types import Detections, LightState

    samples = _samples(tmp_path)
    right = np.array([[150, 80, 170, 140]], np.float32)
    script = iter([Detections(right, np.array([0.9], np.float32), np.array([int(LightState.RED)], np.int8)),
                   Detections(np.zeros((0, 4), np.float32), np.zeros(0, np.float32), np.zeros(0, np.int8)),
                   Detections(right + 100, np.array([0.8], np.float32), np.array([int(LightState.GREEN)], np.int8)),
                   Detections(right, np.array([0.7], np.float32), np.array([int(LightState.GREEN)], np.int8))])
    cases = collect_cases(lambda im: next(script), samples)
    where = {k: [c.image for c in v] for k, v in cases.items()}
    names = [str(s.image) for s in samples]
    assert where == {"tp": [names[0]], "fn": [names[1], names[2]], "fp": [names[2]], "state": [names[3]]}
    assert cases["state"][0].caption.startswith("green, labelled red")
    pic = strip_image(cases, "test")
    assert pic.ndim == 3 and pic.shape[1] == 1060 and pic.shape[0] > 4 * 150


def test_report_has_the_ablation_table_and_the_annotated_frames(tmp_path):
    from tlr.datasets import write_dataset

    samples = _samples(tmp_path)
    write_dataset(samples, tmp_path / "labels.csv", "csv")
    results = tmp_path / "results"
    results.mkdir()
    row = lambda f1: {"params": 2475931, "train_min": 6.5, "threshold": 0.4, "fps_1280x720": 41.2,
                      **{k: {"tp": 10, "fp": 2, "fn": 3, "precision": 0.833, "recall": 0.769, "f1": f1,
                             "recall_by_height": {"<16": 0.5, "16-32": 0.8, ">32": None}} for k in ("val", "cross")}}
    (results / "detector_ablation.json").write_text(json.dumps({
        "machine": "ablation machine", "budget": {"epochs": 2, "steps_per_epoch": 300, "batch_size": 16, "lr": 0.002,
                                                  "seed": 0, "crop": [224, 224], "input": [1024, 576]},
        "rows": {"ours": row(0.8), "mf": row(0.7)}}))
    out = tmp_path / "report"
    p = subprocess.run([sys.executable, "-m", "tlr.cli", "report", "--out", str(out), "--results", str(results),
                        "--frames", str(tmp_path / "labels.csv")], capture_output=True, text=True, timeout=300)
    assert p.returncode == 0, p.stderr
    html = (out / "report.html").read_text()
    assert "<td>ours</td><td>2.5 M</td><td>6.5</td><td>0.4</td><td>10</td><td>2</td><td>3</td>" in html
    assert "<td><b>0.800</b></td>" in html and "0.853 / 0.842 / 17.92" in html   # ours beside the paper's
    assert "ablation machine" in html
    assert "Annotated frames" in html
    strips = sorted(out.glob("strip_*.png"))
    assert len(strips) == 1 and f"]({strips[0].name})" in (out / "report.md").read_text()


def test_report_frames_and_rerun_errors_are_one_line(tmp_path):
    results = Path(__file__).resolve().parents[1] / "benchmarks" / "results"
    for extra, words in ((["--frames", str(tmp_path / "none.csv")], "label file not found"),
                         (["--rerun", "-1"], "minutes must be positive")):
        p = subprocess.run([sys.executable, "-m", "tlr.cli", "report", "--out", str(tmp_path / "r"), "--results",
                            str(results), *extra], capture_output=True, text=True, timeout=120)
        assert p.returncode != 0 and len(p.stderr.strip().splitlines()) == 1 and words in p.stderr, p.stderr
        assert not (tmp_path / "r").exists()
    from tlr.errors import TlrError
    from tlr.report import rerun_benchmarks

    (tmp_path / "a" / "b").mkdir(parents=True)
    with pytest.raises(TlrError, match="source checkout"):
        rerun_benchmarks(tmp_path / "a" / "b", 5)


@pytest.mark.skipif(not __import__("shutil").which("chromium"), reason="no Chromium (Debian package chromium)")
def test_report_renders_in_headless_chromium(tmp_path):
    """The committed results' page in a real browser: the screenshot has the page's tables and
    figures (a tall, mostly white page with dark text and coloured plots), not an error page."""
    import cv2
    import numpy as np

    from tlr.report import build_report

    results = Path(__file__).resolve().parents[1] / "benchmarks" / "results"
    build_report(tmp_path, results, DEFAULT_MODEL, frames=[])
    shot = tmp_path / "shot.png"
    subprocess.run(["chromium", "--headless=new", "--no-sandbox", "--disable-gpu", "--hide-scrollbars",
                    "--window-size=1200,6000", f"--screenshot={shot}", (tmp_path / "report.html").as_uri()],
                   capture_output=True, timeout=120, check=True)
    img = cv2.imread(str(shot))
    assert img is not None and img.shape[:2] == (6000, 1200)
    hsv = cv2.cvtColor(img, cv2.COLOR_BGR2HSV)
    coloured = ((hsv[..., 1] > 80) & (hsv[..., 2] > 60)).mean()   # the plots' lines and bars
    dark = (img.max(axis=2) < 80).mean()                          # text and table rules
    assert coloured > 0.002 and dark > 0.005, (coloured, dark)


def test_rerun_runs_what_fits_in_the_time_and_keeps_the_rest(tmp_path, monkeypatch):
    import tlr.report as report

    bench = tmp_path / "benchmarks"
    (bench / "results").mkdir(parents=True)
    (bench / "cross_domain.py").write_text("")
    (bench / "quick.py").write_text("from pathlib import Path\nPath('benchmarks/results/quick.json').write_text('{}')\n")
    (bench / "broken.py").write_text("raise SystemExit('error: no data')\n")
    (bench / "slow.py").write_text("from pathlib import Path\nPath('benchmarks/results/slow.json').write_text('{}')\n")
    monkeypatch.setattr(report, "RERUN", (("quick", ["benchmarks/quick.py"], 0.01), ("broken", ["benchmarks/broken.py"], 0.01),
                                          ("slow", ["benchmarks/slow.py"], 60)))
    said = []
    done = report.rerun_benchmarks(bench / "results", 5, said.append)
    assert done == ["quick"] and (bench / "results" / "quick.json").exists()
    assert not (bench / "results" / "slow.json").exists()
    assert any("broken failed (error: no data)" in s for s in said) and any("slow skipped" in s for s in said)
