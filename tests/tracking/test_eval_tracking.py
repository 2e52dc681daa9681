import json
import subprocess
import sys

from helpers import shared_data
from tlr.datasets import read_dataset
from tlr.eval.tracking import evaluate_tracking, light_runs
from tlr.synth.generator import SynthConfig, write_synth


def test_runs_and_metrics_on_synthetic(tmp_path):
    write_synth(SynthConfig(width=640, height=360, frames=12, seed=2), tmp_path / "s")
    samples = read_dataset(tmp_path / "s" / "labels.csv")
    runs = light_runs(samples, min_height=6)
    assert runs and all(len(r.frames) == len(r.boxes) >= 3 for r in runs)
    r = evaluate_tracking(samples, min_height=6)
    assert 0 <= r["mean_iou"] <= 1 and 0 <= r["auc"] <= 1 and r["fps"] > 0
    assert r["frames"] == sum(len(x.frames) - 1 for x in runs)
    succ = r["success_curve"]["success"]
    assert succ[0] >= succ[-1] and all(a >= b for a, b in zip(succ, succ[1:]))


def test_cli_on_udacity_writes_json_and_plots(tmp_path):
    labels = shared_data("udacity_site") / "labels.csv"
    out = tmp_path / "ud.json"
    r = subprocess.run([sys.executable, "-m", "tlr.cli", "eval", "tracking", "--labels", str(labels), "--json", str(out)],
                       capture_output=True, text=True)
    assert r.returncode == 0, r.stderr
    data = json.loads(out.read_text())
    for key in ("mean_iou", "auc", "centre_error", "fps"):
        assert key in data
    assert data["mean_iou"] > 0.7
    assert (tmp_path / "ud_success.png").stat().st_size > 1000 and (tmp_path / "ud_precision.png").exists()
