"""`tlr batch`: many recordings, one summary; in-process and on a local Ray."""

import csv
import json
import shutil
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest

from tlr.batch import BatchOptions, expand_inputs, find_events, output_names, run_batch
from tlr.detector.runtime import DEFAULT_MODEL
from tlr.errors import TlrError
from tlr.synth.generator import SynthConfig, write_synth

pytestmark = pytest.mark.skipif(not DEFAULT_MODEL.exists(), reason="no shipped model")
CRASH_ONCE = Path(__file__).parent / "fixtures" / "ray_crash_once"


@pytest.fixture(scope="module")
def clips(tmp_path_factory):
    """Six short synthetic videos and one corrupt file in one folder."""
    root = tmp_path_factory.mktemp("batch")
    folder = root / "in"
    folder.mkdir()
    for seed in range(6):
        out = root / f"s{seed}"
        write_synth(SynthConfig(width=640, height=360, frames=20, seed=seed), out, video=True)
        shutil.copy(next(out.glob("*.mp4")), folder / f"clip{seed}.mp4")
    (folder / "broken.mp4").write_bytes(b"\x00\x00\x00\x18ftypmp42" + b"garbage" * 100)
    return folder


def _check_summary(out: Path, summary: dict, done: int, failed: int) -> None:
    t = summary["totals"]
    assert t["recordings"] == done + failed and t["failed"] == failed
    rows = {r["name"]: r for r in summary["recordings"]}
    bad = rows["broken"]
    assert bad["status"] == "failed" and "broken.mp4" in bad["error"] and "\n" not in bad["error"]
    per = [json.loads((out / n / "summary.json").read_text()) for n, r in rows.items() if r["status"] != "failed"]
    assert len(per) == done
    assert t["frames"] == sum(s["frames_processed"] for s in per)
    assert t["tracks"] == sum(s["tracks"] for s in per)
    assert t["light_frames_by_state"] == {k: sum(s["light_frames_by_state"].get(k, 0) for s in per)
                                         for k in t["light_frames_by_state"]}
    assert json.loads((out / "summary.json").read_text())["totals"] == t
    with open(out / "summary.csv", newline="") as f:
        table = list(csv.DictReader(f))
    assert len(table) == done + failed and {r["status"] for r in table} <= {"done", "skipped", "failed"}
    assert not (out / ".partial").exists()


def test_inputs_expand_from_folders_globs_and_lists(clips, tmp_path):
    lst = tmp_path / "list.txt"
    lst.write_text(f"# my drives\n{clips / 'clip0.mp4'}\n{clips / 'clip1.mp4'}\n\n")
    assert expand_inputs([str(lst)]) == [clips / "clip0.mp4", clips / "clip1.mp4"]
    assert len(expand_inputs([str(clips)])) == 7
    assert expand_inputs([str(clips / "clip[23].mp4"), str(clips / "clip2.mp4")]) == [clips / "clip2.mp4", clips / "clip3.mp4"]
    assert output_names([Path("a/x.mp4"), Path("b/x.mp4")]) == ["x", "x_2"]
    with pytest.raises(TlrError, match="input not found"):
        expand_inputs([str(tmp_path / "nope.mp4")])
    with pytest.raises(TlrError, match="no file matches"):
        expand_inputs([str(tmp_path / "*.bag")])


def test_batch_in_process_records_failures_and_resumes(clips, tmp_path):
    inputs = [str(clips / f"clip{k}.mp4") for k in range(3)] + [str(clips / "broken.mp4")]
    out = tmp_path / "out"
    r = subprocess.run([sys.executable, "-m", "tlr.cli", "batch", *inputs, "--out", str(out), "--ray", "off",
                        "--no-video"], capture_output=True, text=True, timeout=600)
    assert r.returncode == 1, r.stderr            # one recording failed
    summary = json.loads((out / "summary.json").read_text())
    assert summary["engine"] == "in-process"
    _check_summary(out, summary, done=3, failed=1)
    assert sorted(p.name for p in (out / "clip0").iterdir()) == ["lights.jsonl", "summary.json", "tracks.mot.txt"]
    # a batch killed while writing clip1 left its staging folder, and no result: a re-run skips
    # the complete ones, redoes clip1 and leaves no staging behind
    shutil.rmtree(out / "clip1")
    (out / ".partial" / "clip1").mkdir(parents=True)
    (out / ".partial" / "clip1" / "lights.jsonl").write_text("{half")
    calls = []
    again = run_batch(inputs, out, BatchOptions(video=False), progress=lambda *a: calls.append(a))
    assert [r["status"] for r in again["recordings"]] == ["skipped", "done", "skipped", "failed"]
    assert calls[-1] == (4, 4, 20) and (1, 4, 20) in calls     # recordings done of all, frames processed
    _check_summary(out, again, done=3, failed=1)


@pytest.mark.ray
def test_batch_on_a_local_ray_with_a_worker_that_dies(clips, tmp_path):
    """Two CPUs, six clips and a corrupt file: six results and one recorded error; the
    first task of each worker kills its worker once (tests/fixtures/ray_crash_once), and Ray's
    retry runs it again; a re-run skips every complete recording."""
    ray = pytest.importorskip("ray")
    marker = tmp_path / "crashed"
    ray.init(num_cpus=2, include_dashboard=False, log_to_driver=False, configure_logging=False,
             runtime_env={"env_vars": {"PYTHONPATH": str(CRASH_ONCE), "TLR_TEST_CRASH_MARKER": str(marker),
                                       "RAY_USAGE_STATS_ENABLED": "0"}})
    try:
        out = tmp_path / "out"
        summary = run_batch([str(clips)], out, BatchOptions(video=False), ray_address="auto", max_retries=2)
        assert marker.exists()                     # a worker did die, and its task was retried
        assert summary["engine"] == "ray"
        _check_summary(out, summary, done=6, failed=1)
        again = run_batch([str(clips)], out, BatchOptions(video=False), ray_address="auto")
        assert again["totals"]["skipped"] == 6 and again["totals"]["done"] == 0
    finally:
        ray.shutdown()


def test_events_are_found_in_the_lights():
    import tempfile

    frames = []
    for k in range(40):
        t = k / 10
        lights = [{"id": 1, "box": [10, 10, 20, 30], "state": "yellow", "flashing": 10 <= k < 30, "confidence": 0.9},
                  {"id": 2, "box": [50, 10, 60, 30], "state": "red" if k < 20 else "green", "flashing": False,
                   "confidence": 0.9},
                  {"id": 3, "box": [80, 10, 80 + 5 + k * 0.2, 10 + 10 + k * 0.4], "state": "red", "flashing": False,
                   "confidence": 0.9}]
        frames.append({"frame": k, "timestamp": t, "lights": lights})
    with tempfile.TemporaryDirectory() as d:
        (Path(d) / "lights.jsonl").write_text("".join(json.dumps(f) + "\n" for f in frames))
        ev = find_events(Path(d), ("flashing", "state-change", "red-approach"))
    by = {(e["kind"], e["track_id"]): e for e in ev}
    assert by[("flashing", 1)]["start_s"] == 1.0 and by[("flashing", 1)]["end_s"] == 2.9
    assert by[("state-change", 2)]["states"] == "red>green" and by[("state-change", 2)]["end_s"] == 2.0
    assert ("red-approach", 3) in by and ("red-approach", 2) not in by   # 3 grew from 10 to 25.6 px while red
    assert len(ev) == 3


def test_long_recordings_are_sharded_and_their_tracks_stitched(tmp_path, monkeypatch):
    """90 frames in shards of 1 s overlapping by 0.5 s: the merged lights cover every frame once,
    a light that one unsharded run follows with one id keeps one id across both boundaries; the
    summary lists the shards and the tracks joined."""
    from tlr.boxes import centre_distance, iou_matrix
    from tlr.datasets import read_dataset

    clip = tmp_path / "clip"
    write_synth(SynthConfig(width=1280, height=720, frames=90, seed=5, speed_mps=(2.0, 3.0)), clip)
    samples = read_dataset(clip / "labels.csv")
    import tlr.batch
    import tlr.pipeline.run

    loads = []
    real = tlr.pipeline.run.make_detector
    monkeypatch.setattr(tlr.pipeline.run, "make_detector", lambda cfg: loads.append(1) or real(cfg))
    tlr.batch._MODELS.clear()
    whole = run_batch([str(clip / "frames")], tmp_path / "whole", BatchOptions(video=False))
    cut = run_batch([str(clip / "frames")], tmp_path / "cut", BatchOptions(video=False, shard_s=1.0, overlap_s=0.5))
    assert whole["totals"]["done"] == cut["totals"]["done"] == 1
    assert len(loads) == 1                    # four runs (one whole, three shards), the models loaded once
    s = json.loads((tmp_path / "cut" / "frames" / "summary.json").read_text())
    assert [sh["frames"] for sh in s["shards"]] == [[0, 45], [30, 75], [60, 90]] and s["stitched_tracks"] >= 1
    recs = [json.loads(line) for line in (tmp_path / "cut" / "frames" / "lights.jsonl").read_text().splitlines()]
    assert [r["frame"] for r in recs] == list(range(90))
    mot = (tmp_path / "cut" / "frames" / "tracks.mot.txt").read_text().splitlines()
    assert len(mot) == sum(len(r["lights"]) for r in recs)

    def ids_per_light(folder):
        out = [json.loads(line) for line in (folder / "lights.jsonl").read_text().splitlines()]
        per = {}
        for k, smp in enumerate(samples):
            boxes = [lt["box"] for lt in out[k]["lights"]]
            if not boxes or not len(smp.boxes):
                continue
            iou = iou_matrix(smp.boxes, np.asarray(boxes, np.float32))
            for g, tid in enumerate(smp.track_ids):
                j = int(iou[g].argmax())
                if iou[g, j] >= 0.3:
                    per.setdefault(int(tid), set()).add(out[k]["lights"][j]["id"])
        return per

    def alone(t):
        """Never within 3 of its heights of another labelled light: a shard's trackers start cold, and
        two tiny heads side by side can swap in its first frames (the tracker's limit, not stitching's)."""
        for smp in samples:
            ids = [int(x) for x in smp.track_ids]
            if t in ids and len(ids) > 1:
                g = ids.index(t)
                d = centre_distance(smp.boxes[g:g + 1], smp.boxes)[0]
                d[g] = np.inf
                if d.min() < 3 * (smp.boxes[g, 3] - smp.boxes[g, 1]):
                    return False
        return True

    a, b = ids_per_light(tmp_path / "whole" / "frames"), ids_per_light(tmp_path / "cut" / "frames")
    # the lights one unsharded run follows with one id through the whole clip (across both boundaries)
    steady = [t for t in a if len(a[t]) == 1 and alone(t)
              and sum(int(t) in [int(x) for x in smp.track_ids] for smp in samples) >= 80]
    assert steady, a   # light 3 with the 0.4.0 detector (the others it follows with one id have a light within 3 heights)
    for t in steady:
        assert len(b[t]) == 1, (t, a[t], b[t])
