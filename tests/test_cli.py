import subprocess
import sys

from helpers import shared_data


def run(*args, cwd=None):
    return subprocess.run([sys.executable, "-m", "tlr.cli", *args], capture_output=True, text=True, cwd=cwd)


def test_help_does_not_import_torch():
    code = "import sys, tlr.cli; tlr.cli.build_parser(); assert 'torch' not in sys.modules; print('ok')"
    r = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True)
    assert r.stdout.strip() == "ok", r.stderr


def test_stats_on_every_fixture(fixtures):
    for path in ("labels.csv", "bdd.json", "bosch.yaml", "lisa/frameAnnotationsBOX.csv", "voc", "yolo", "coco.json"):
        r = run("data", "stats", str(fixtures / path))
        assert r.returncode == 0, r.stderr
        assert "boxes per state" in r.stdout


def test_bad_input_is_one_line_and_nonzero(fixtures, tmp_path):
    for args in (["data", "stats", str(tmp_path / "missing.csv")],
                 ["data", "stats", str(fixtures / "labels_bad_number.csv")],
                 ["data", "show", str(fixtures / "labels.csv"), "--out", str(tmp_path / "o")],  # fx_empty.png missing
                 ["synth", "--out", str(tmp_path / "s"), "--frames", "0"]):
        r = run(*args)
        assert r.returncode == 2, (args, r.stdout, r.stderr)
        assert r.stderr.startswith("tlr: error:") and r.stderr.count("\n") == 1, r.stderr
    r = run("synth", "--out", str(tmp_path / "s"), "--size", "big")
    assert r.returncode == 2 and "WIDTHxHEIGHT" in r.stderr


def test_synth_then_show_end_to_end(tmp_path):
    r = run("synth", "--out", str(tmp_path / "s"), "--frames", "3", "--size", "320x180")
    assert r.returncode == 0, r.stderr
    r = run("data", "show", str(tmp_path / "s" / "labels.csv"), "--out", str(tmp_path / "shown"))
    assert r.returncode == 0, r.stderr
    assert len(list((tmp_path / "shown").glob("*.jpg"))) == 3


def test_shared_dtld_stats():
    path = shared_data("dtld") / "labels.csv"
    r = run("data", "stats", str(path))
    assert r.returncode == 0
    assert "images               1276" in r.stdout and "boxes                2494" in r.stdout
    for line in ("green        1286", "red          908", "yellow       288", "off          12"):
        assert line in r.stdout


def test_invalid_options_and_config_values_fail_before_anything_is_written(tmp_path, fixtures):
    bad = tmp_path / "typo.yaml"
    bad.write_text("state:\n  yellow_after_red: bogus\n")
    typo = tmp_path / "typo2.yaml"
    typo.write_text("tracking:\n  n_particle: 30\n")
    video = str(fixtures / "fx_scene.png")   # never opened: the config fails first
    cases = [
        (["run", video, "--out", str(tmp_path / "o1"), "--config", str(bad)], f"{bad}: state.yellow_after_red: must be one of"),
        (["run", video, "--out", str(tmp_path / "o2"), "--config", str(typo)], f"{typo}: tracking: unknown key 'n_particle'; did you mean 'n_particles'?"),
        (["run", video, "--out", str(tmp_path / "o3"), "--set", "buffer.max_misses=0"], "buffer.max_misses: must be >= 1; found 0"),
        (["run", video, "--out", str(tmp_path / "o4"), "--set", "roi.size=100"], "roi.size: must be a multiple of 32"),
        (["run", video, "--out", str(tmp_path / "o5"), "--threads", "0"], "--threads: must be >= 1"),
        (["run", video, "--out", str(tmp_path / "o6"), "--source-fps", "-5"], "--source-fps: must be >= 0"),
        (["run", video, "--out", str(tmp_path / "o7"), "--set", "nokey"], "--set needs KEY=VALUE"),
    ]
    for args, expected in cases:
        r = run(*args)
        assert r.returncode == 2, (args, r.stderr)
        assert r.stderr.startswith("tlr: error:") and r.stderr.count("\n") == 1, r.stderr
        assert expected in r.stderr, (expected, r.stderr)
        assert not (tmp_path / args[3].rsplit("/", 1)[-1]).exists(), args


def test_config_writes_the_defaults_and_set_overrides_them(tmp_path):
    import yaml

    from tlr.config import from_dict, load_config
    from tlr.pipeline.config import PipelineConfig

    r = run("config", "--out", str(tmp_path / "c.yaml"))
    assert r.returncode == 0, r.stderr
    assert from_dict(PipelineConfig, yaml.safe_load((tmp_path / "c.yaml").read_text())) == PipelineConfig()
    cfg = load_config(tmp_path / "c.yaml", PipelineConfig, ["state.hold_s=2", "tracking.channels=[hsv]"])
    assert cfg.state.hold_s == 2.0 and cfg.tracking.channels == ("hsv",)


def test_detect_is_all_or_nothing(tmp_path, fixtures):
    import shutil

    pytest = __import__("pytest")
    from tlr.detector.runtime import DEFAULT_MODEL
    if not DEFAULT_MODEL.exists():
        pytest.skip("no shipped model")
    folder = tmp_path / "imgs"
    folder.mkdir()
    shutil.copy(fixtures / "fx_scene.png", folder / "a.png")
    (folder / "b.png").write_bytes(b"not an image")
    r = run("detect", str(folder), "--out", str(tmp_path / "out"))
    assert r.returncode == 2 and "b.png" in r.stderr, r.stderr
    assert list((tmp_path / "out").iterdir()) == []
    (folder / "b.png").unlink()
    r = run("detect", str(folder), "--out", str(tmp_path / "out"))
    assert r.returncode == 0, r.stderr
    assert sorted(p.name for p in (tmp_path / "out").iterdir()) == ["a.jpg", "detections.json"]


def test_cli_reference_is_current():
    """docs/cli.md is generated from the parser; change an option and this fails until it is rerun."""
    from pathlib import Path

    script = Path(__file__).resolve().parents[1] / "docs" / "make_cli_md.py"
    r = subprocess.run([sys.executable, str(script), "--check"], capture_output=True, text=True)
    assert r.returncode == 0, r.stderr


def test_mine_writes_a_file_training_reads(tmp_path):
    import pytest

    from tlr.detector.runtime import DEFAULT_MODEL
    if not DEFAULT_MODEL.exists():
        pytest.skip("no shipped model")
    from tlr.detector.negatives import read_mined

    r = run("synth", "--out", str(tmp_path / "s"), "--frames", "2", "--size", "320x180")
    assert r.returncode == 0, r.stderr
    out = tmp_path / "neg.json"
    r = run("mine", "--labels", str(tmp_path / "s" / "labels.csv"), "--score", "0.05", "--out", str(out))
    assert r.returncode == 0, r.stderr
    assert "unmatched detections" in r.stdout and isinstance(read_mined(out), dict)
    r = run("mine", "--labels", str(tmp_path / "missing.csv"), "--out", str(tmp_path / "n2.json"))
    assert r.returncode == 2 and r.stderr.startswith("tlr: error:") and r.stderr.count("\n") == 1, r.stderr
    assert not (tmp_path / "n2.json").exists()
