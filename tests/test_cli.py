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
