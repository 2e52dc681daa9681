"""`tlr report`: the page's numbers are the results files' numbers."""

import json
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
    p = subprocess.run([sys.executable, "-m", "tlr.cli", "report", "--out", str(out), "--results", str(results)],
                       capture_output=True, text=True, timeout=300)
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
                        str(tmp_path)], capture_output=True, text=True, timeout=120)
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
