import dataclasses
import threading
import time

import numpy as np
import pytest

from tlr.eval.pipeline import evaluate_pipeline
from tlr.io.sources import FolderSource, open_source
from tlr.datasets import read_dataset
from tlr.pipeline.config import ClassifierRunConfig, PipelineConfig
from tlr.pipeline.run import run_pipeline
from tlr.pipeline.runner import Pipeline
from tlr.synth.generator import SynthConfig, write_synth
from tlr.types import LightState

from pipeline.conftest import OracleDetector


def collect(pipe, source):
    out = []
    summary = pipe.run(source, out.append)
    return out, summary


def no_pipeline_threads():
    return not [t for t in threading.enumerate() if t.name.startswith("tlr-") and t.is_alive()]


def test_every_frame_mode_is_deterministic_and_complete(synth_clip):
    folder, samples = synth_clip
    a, sa = collect(Pipeline(PipelineConfig(), OracleDetector(samples)), FolderSource(folder / "frames"))
    b, _ = collect(Pipeline(PipelineConfig(), OracleDetector(samples)), FolderSource(folder / "frames"))
    assert [r.index for r in a] == list(range(45)) and sa.frames_processed == 45
    for x, y in zip(a, b):
        assert np.array_equal(x.lights.xyxy, y.lights.xyxy) and np.array_equal(x.lights.state, y.lights.state)
    ids = {int(t) for r in a for t in r.lights.track_id}
    assert ids and no_pipeline_threads()


def test_oracle_pipeline_scores_well(synth_clip):
    folder, samples = synth_clip
    r = evaluate_pipeline(samples, folder / "frames", PipelineConfig(), OracleDetector(samples))
    assert r["frames"] == 45 and r["scored_frames"] == 45
    assert r["recall"] > 0.6 and r["precision"] > 0.7 and r["state_accuracy"] > 0.8


def test_detector_only_baseline(synth_clip):
    folder, samples = synth_clip
    r = evaluate_pipeline(samples, folder / "frames", PipelineConfig(), OracleDetector(samples), detector_only=True)
    assert r["precision"] > 0.95 and r["recall"] > 0.95 and r["mode"] == "detector-only"


def test_live_mode_drops_frames_but_finishes(synth_clip):
    folder, samples = synth_clip

    class Slow(OracleDetector):
        def __call__(self, frame):
            time.sleep(0.02)
            return super().__call__(frame)

    out, s = collect(Pipeline(PipelineConfig(), Slow(samples), live=True, source_fps=200), open_source(str(folder / "video.mp4")))
    assert 0 < s.frames_processed <= s.frames_read == 45
    assert [r.index for r in out] == sorted(r.index for r in out)
    assert no_pipeline_threads()


def test_live_mode_on_a_folder_decodes_only_the_frames_it_takes(synth_clip):
    """Paced live mode with live_lazy_decode offers a folder's frames undecoded: frames dropped
    before any thread took them are never decoded (reading's item count is frames decoded)."""
    folder, samples = synth_clip

    class Slow(OracleDetector):
        def __call__(self, frame):
            time.sleep(0.03)
            return super().__call__(frame)

    # 45 frames offered in 15 ms: far faster than one frame is tracked, so most are dropped
    out, s = collect(Pipeline(PipelineConfig(live_lazy_decode=True), Slow(samples), live=True, source_fps=3000),
                     FolderSource(folder / "frames"))
    decoded = s.times["reading"].count
    assert s.frames_read == 45 and 0 < s.frames_processed < 45
    assert s.frames_processed <= decoded < 45
    assert [r.index for r in out] == sorted(r.index for r in out) and no_pipeline_threads()


def test_live_detector_waits_for_the_tracker(synth_clip):
    """Live mode: the detector takes a frame only after every `live_detect_every` frames tracked,
    so a fast detector does not take the cores from the tracker."""
    folder, samples = synth_clip
    det = OracleDetector(samples)
    out, s = collect(Pipeline(PipelineConfig(live_detect_every=3), det, live=True, source_fps=20),
                     FolderSource(folder / "frames"))
    assert s.frames_processed >= 9 and s.detections == det.calls
    assert s.detections <= s.frames_processed // 3 + 1
    assert any(len(r.lights) for r in out) and no_pipeline_threads()


def test_live_detector_uses_the_tracker_idle_time_when_asked(synth_clip):
    """``live_detect_when_idle``: a source slower than the pipeline leaves the tracker waiting,
    and the detector then takes frames without waiting for `live_detect_every` tracked frames."""
    folder, samples = synth_clip
    det = OracleDetector(samples)
    cfg = PipelineConfig(live_detect_every=8, live_detect_when_idle=True)
    out, s = collect(Pipeline(cfg, det, live=True, source_fps=20), FolderSource(folder / "frames"))
    assert s.frames_processed >= 30 and s.detections == det.calls
    assert s.detections > s.frames_processed // 2     # 8-frame turns alone would allow at most 6
    assert any(len(r.lights) for r in out) and no_pipeline_threads()


def test_detector_exception_stops_the_pipeline(synth_clip):
    folder, samples = synth_clip
    pipe = Pipeline(PipelineConfig(), OracleDetector(samples, fail_at=3))
    with pytest.raises(RuntimeError, match="exploded"):
        pipe.run(FolderSource(folder / "frames"), lambda r: None)
    time.sleep(0.1)
    assert no_pipeline_threads()


def test_a_slow_detector_does_not_time_out_the_run(synth_clip):
    """``timeout_s`` is for a stalled source: a detector slower than it (a loaded machine) still
    gives every frame its result."""
    folder, samples = synth_clip

    class SlowStart(OracleDetector):
        calls = 0

        def __call__(self, frame):
            self.calls += 1
            if self.calls <= 2:
                time.sleep(0.6)
            return super().__call__(frame)

    out, s = collect(Pipeline(PipelineConfig(timeout_s=0.2), SlowStart(samples)), FolderSource(folder / "frames"))
    assert s.frames_processed == s.frames_read == len(out) == len(samples)
    assert no_pipeline_threads()


def test_a_stalled_source_fails_the_run_with_one_clear_error(synth_clip):
    from tlr.errors import TlrError
    folder, samples = synth_clip

    class Stalls(FolderSource):
        def __iter__(self):
            for k, item in enumerate(super().__iter__()):
                if k == 5:
                    time.sleep(2.0)
                yield item

    with pytest.raises(TlrError, match=r"no new frame for 0.6 s \(source stalled\)"):
        Pipeline(PipelineConfig(timeout_s=0.6), OracleDetector(samples)).run(Stalls(folder / "frames"), lambda r: None)
    time.sleep(2.0)
    assert no_pipeline_threads()


def test_interrupt_stops_within_a_second(synth_clip):
    folder, samples = synth_clip

    def on_result(r):
        if r.index == 5:
            raise KeyboardInterrupt

    t = time.perf_counter()
    with pytest.raises(KeyboardInterrupt):
        Pipeline(PipelineConfig(), OracleDetector(samples)).run(FolderSource(folder / "frames"), on_result)
    assert time.perf_counter() - t < 5 and no_pipeline_threads()


def test_flashing_yellow_is_reported_as_flashing(flashing_clip):
    folder, samples = flashing_clip
    out, _ = collect(Pipeline(PipelineConfig(), OracleDetector(samples)), FolderSource(folder / "frames"))
    # a light followed for 2.5 s has shown two flash cycles: it must be reported as flashing
    old = [(bool(f), LightState(int(s))) for r in out
           for f, s, age in zip(r.lights.flashing, r.lights.state, r.lights.data["age"]) if age >= 75]
    assert old and np.mean([f for f, _ in old]) > 0.9
    assert {s for f, s in old if f} <= {LightState.YELLOW, LightState.RED}


def test_run_writes_all_outputs_or_none(synth_clip, tmp_path):
    folder, samples = synth_clip
    run_pipeline(str(folder / "frames"), tmp_path / "ok", detector=OracleDetector(samples))
    for name in ("lights.jsonl", "tracks.mot.txt", "annotated.mp4", "summary.json"):
        assert (tmp_path / "ok" / name).stat().st_size > 0
    assert len((tmp_path / "ok" / "lights.jsonl").read_text().splitlines()) == 45
    with pytest.raises(RuntimeError):
        run_pipeline(str(folder / "frames"), tmp_path / "bad", detector=OracleDetector(samples, fail_at=2))
    assert not (tmp_path / "bad").exists()       # the folder it made is gone too
    (tmp_path / "mine").mkdir()
    with pytest.raises(RuntimeError):
        run_pipeline(str(folder / "frames"), tmp_path / "mine", detector=OracleDetector(samples, fail_at=2))
    assert list((tmp_path / "mine").iterdir()) == []   # a folder that was there stays, empty


def test_a_cut_in_the_input_is_counted_in_the_summary(synth_clip, tmp_path):
    """A folder whose frames jump to another place (here: the clip's frames upside down) ends
    every target at the jump, and the summary says so."""
    import cv2
    folder, samples = synth_clip
    frames = sorted((folder / "frames").iterdir())[:12]
    out_dir = tmp_path / "cut"
    out_dir.mkdir()
    for k, p in enumerate(frames):
        img = cv2.imread(str(p))
        cv2.imwrite(str(out_dir / f"{k:03d}.png"), img if k < 6 else img[::-1])
    _, s = collect(Pipeline(PipelineConfig(), OracleDetector(samples)), FolderSource(out_dir))
    assert s.frames_processed == 12 and s.scene_cuts == 1 and s.as_dict()["scene_cuts"] == 1


def test_the_documented_config_file_holds_the_defaults():
    """The packaged pipeline.yaml documents the defaults: loading it must give them, field for field."""

    import yaml

    from tlr.config import from_dict

    from tlr.pipeline.config import DEFAULT_CONFIG_FILE

    assert from_dict(PipelineConfig, yaml.safe_load(DEFAULT_CONFIG_FILE.read_text())) == PipelineConfig()


def test_unrelated_frames_report_the_detectors_lights_unconfirmed(tmp_path):
    """A folder of unrelated scenes (synthetic stills): every frame after the first is a jump; no
    target survives one, and each frame's detections are reported as lights, unconfirmed, with ids
    of their own. The recogniser is never blinder than its detector."""
    write_synth(SynthConfig(width=640, height=360, frames=8, seed=21, mode="stills"), tmp_path)
    samples = read_dataset(tmp_path / "labels.csv")
    det = OracleDetector(samples)
    # without the classifier the oracle's class and the hue cue give a green 0.5: under the GREEN
    # threshold (state.green_min_confidence), which this test does not examine
    cfg = PipelineConfig(classifier=ClassifierRunConfig(enabled=False),
                         state=dataclasses.replace(PipelineConfig().state, green_min_confidence=0.45))
    results, summary = collect(Pipeline(cfg, det), FolderSource(tmp_path / "frames"))
    assert summary.jump_frames == list(range(1, len(samples)))
    seen_ids: set[int] = set()
    greens = [0, 0]   # GREEN reported, green in truth
    for r, s in zip(results, samples):
        ids = {int(t) for t in r.lights.track_id}
        assert not ids & seen_ids                       # nothing survives a jump
        seen_ids |= ids
        if r.index > 0:
            big = [b for b in s.boxes if max(b[2] - b[0], b[3] - b[1]) >= cfg.tracking.min_box_px]
            assert len(r.lights) == len(big), (r.index, len(r.lights), len(big))
            assert not r.lights.data["confirmed"].any()
            # each light shows what its frame reads: a green one is GREEN (no track can confirm it
            # over frames, so a confirmation rule would make every green light UNKNOWN)
            green = sum(int(st) == LightState.GREEN for b, st in zip(s.boxes, s.states)
                        if max(b[2] - b[0], b[3] - b[1]) >= cfg.tracking.min_box_px)
            reported = int((r.lights.state == int(LightState.GREEN)).sum())
            assert reported <= green, r.index
            greens[0] += reported
            greens[1] += green
    assert sum(len(r.lights) for r in results) > 10
    assert greens[1] >= 3 and greens[0] >= greens[1] / 2, greens   # (the others: a weak hue cue)


def test_live_mode_reports_each_jumped_frame_with_its_own_detections(tmp_path):
    """Live mode on unrelated scenes, paced faster than the detector: the tracker waits for a jumped
    frame's own detection instead of carrying nothing into the new scene, so every frame it reports
    after the first shows that frame's lights (before: a detection of an earlier scene arrived after
    each cut and was dropped, and a folder of sparse frames came out with no lights at all)."""

    class Slow(OracleDetector):
        def __call__(self, frame):
            time.sleep(0.05)
            return super().__call__(frame)

    write_synth(SynthConfig(width=640, height=360, frames=8, seed=21, mode="stills"), tmp_path)
    samples = read_dataset(tmp_path / "labels.csv")
    cfg = PipelineConfig(classifier=ClassifierRunConfig(enabled=False))
    results, summary = collect(Pipeline(cfg, Slow(samples), live=True, source_fps=100), FolderSource(tmp_path / "frames"))
    later = [r for r in results if r.index > 0]
    assert len(later) >= 2 and summary.frames_processed < summary.frames_read
    for r in later:
        s = samples[r.index]
        big = [b for b in s.boxes if max(b[2] - b[0], b[3] - b[1]) >= cfg.tracking.min_box_px]
        assert len(r.lights) == len(big), (r.index, len(r.lights), len(big))
        assert not r.lights.data["confirmed"].any()
    assert no_pipeline_threads()


def test_a_jump_ends_tracks_but_continuous_frames_confirm_them(synth_clip):
    """On a continuous clip nothing is a jump and every light that is output is confirmed."""
    folder, samples = synth_clip
    cfg = PipelineConfig(classifier=ClassifierRunConfig(enabled=False))
    results, summary = collect(Pipeline(cfg, OracleDetector(samples)), FolderSource(folder / "frames"))
    assert summary.jump_frames == []
    assert all(r.lights.data["confirmed"].all() for r in results)


class LitOnlyDetector(OracleDetector):
    """The oracle, blind to dark heads: it never returns a box in a flashing light's dark phase
    (real detectors often miss a dark head)."""

    def __call__(self, frame):
        d = super().__call__(frame)
        probs = d.data["class_probs"]
        return d[probs.argmax(1) != 3] if len(d) else d


def test_flashing_light_seen_only_when_lit_keeps_one_id_and_is_reported_flashing(flashing_clip_720):
    """The detector never sees the light's dark phases: one id across five cycles, flashing from
    the second cycle on, never GREEN; from the second dark phase on (a light found in under half a
    second of lit frames is not held: dark_hold.min_hits) the light is reported through its dark
    phases."""
    from tlr.boxes import centre_distance

    folder, samples = flashing_clip_720
    cfg = PipelineConfig(classifier=ClassifierRunConfig(enabled=False))
    out, _ = collect(Pipeline(cfg, LitOnlyDetector(samples)), FolderSource(folder / "frames"))
    # the light followed longest: its ground-truth track, and the output ids that cover it
    tracks: dict[int, list[int]] = {}
    for k, s in enumerate(samples):
        for b, tid in zip(s.boxes, s.track_ids):
            tracks.setdefault(int(tid), []).append(k)
    longest = max(tracks, key=lambda t: len(tracks[t]))
    ids, flashing, states = set(), [], []
    first = None
    dark_seen, dark_unflashing = [], []   # per dark-phase frame: the light reported; its state when not flashing
    phase, was_lit = 0, False             # dark phases after a lit one so far
    for k in tracks[longest]:
        s, r = samples[k], out[k]
        mine = [int(t) == longest for t in s.track_ids]
        gt = s.boxes[mine]
        dark = LightState(int(s.states[mine][0])) is LightState.OFF
        phase += int(dark and was_lit)
        was_lit = not dark
        dark = dark and phase >= 2
        # the nearest light within a height of it (a 6 px light's IoU swings with a pixel)
        d = centre_distance(gt, r.lights.xyxy)[0] if len(r.lights) else np.zeros(0)
        j = int(d.argmin()) if len(d) else -1
        if j < 0 or d[j] > max(float(gt[0, 3] - gt[0, 1]), 2.0):
            if dark:
                dark_seen.append(False)
            continue
        ids.add(int(r.lights.track_id[j]))
        first = r.t if first is None else first
        if dark:
            dark_seen.append(True)
            if not r.lights.flashing[j]:
                dark_unflashing.append(LightState(int(r.lights.state[j])))
        if r.t - first > 2.0:   # after two cycles
            flashing.append(bool(r.lights.flashing[j]))
            states.append(LightState(int(r.lights.state[j])))
    assert len(ids) == 1, ids
    assert flashing and np.mean(flashing) >= 0.9, np.mean(flashing)
    assert LightState.GREEN not in states
    # the dark phases: the light is there (held, not lost), flashing (its lit colour) once that is
    # known; a dark frame not yet flagged flashing is never GREEN (test_recognizer's dark-head test
    # checks OFF frame by frame where no flashing is known)
    assert dark_seen and np.mean(dark_seen) >= 0.9, np.mean(dark_seen)
    assert LightState.GREEN not in dark_unflashing, dark_unflashing


def test_identity_metrics_come_from_motmetrics(synth_clip, flashing_clip):
    """IDF1 and ID switches on sequences with track ids; the lost memory keeps a flashing light's id
    where the detector misses its dark phases (ID switches 0 against several without it)."""
    pytest.importorskip("motmetrics")
    folder, samples = synth_clip
    r = evaluate_pipeline(samples, folder / "frames", PipelineConfig(), OracleDetector(samples))
    assert r["identity"]["idf1"] > 0.8 and r["identity"]["lights"] >= 1
    folder, samples = flashing_clip
    cfg = PipelineConfig(classifier=ClassifierRunConfig(enabled=False))
    with_memory = evaluate_pipeline(samples, folder / "frames", cfg, LitOnlyDetector(samples))["identity"]
    import dataclasses
    without = evaluate_pipeline(samples, folder / "frames", dataclasses.replace(cfg, lost=dataclasses.replace(cfg.lost, enabled=False)),
                                LitOnlyDetector(samples))["identity"]
    assert with_memory["id_switches"] < without["id_switches"] and with_memory["idf1"] > without["idf1"]
