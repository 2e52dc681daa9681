"""Ctrl-C at any moment of a run: exit 130, one line, no traceback, no core dump, no outputs."""

import signal
import subprocess
import sys
import time

import pytest

from tlr.detector.runtime import DEFAULT_MODEL


@pytest.mark.skipif(not DEFAULT_MODEL.exists(), reason="no shipped model")
def test_ctrl_c_during_start_up_and_run_exits_130(tmp_path):
    subprocess.run([sys.executable, "-m", "tlr.cli", "synth", "--out", str(tmp_path / "clip"), "--frames", "60",
                    "--size", "640x360", "--video"], check=True, capture_output=True)
    video = str(tmp_path / "clip" / "video.mp4")
    for k, delay in enumerate((0.2, 0.6, 1.0, 1.5, 2.2, 3.0, 4.0)):
        out = tmp_path / f"out{k}"
        p = subprocess.Popen([sys.executable, "-m", "tlr.cli", "run", video, "--out", str(out)],
                             stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)
        time.sleep(delay)
        p.send_signal(signal.SIGINT)
        _, err = p.communicate(timeout=120)
        if p.returncode == 0:      # finished before the signal: nothing to check
            continue
        assert "Traceback" not in err and "terminate called" not in err, (delay, err)
        if p.returncode == -signal.SIGINT:
            # the signal came as the interpreter was shutting down after a finished run (Python
            # restores the default action then): the shell reports 130 all the same, and the
            # outputs, committed before, are complete
            assert (out / "summary.json").exists(), (delay, err)
            continue
        assert p.returncode == 130, (delay, p.returncode, err)
        assert err.strip().splitlines()[-1] == "tlr: interrupted", (delay, err)
        assert not (out / "lights.jsonl").exists(), delay


def test_ctrl_c_inside_a_native_modules_import_is_an_interruption(monkeypatch, capsys):
    """pybind11 turns a KeyboardInterrupt during a native module's initialisation into
    "ImportError: initialization failed" (seen with onnxruntime on a loaded machine): one line and
    130 all the same, while the same error without Ctrl-C stays an error."""
    import argparse

    import tlr.cli as cli

    def command(args):
        try:
            cli._command_interrupted(signal.SIGINT, None)   # what Ctrl-C does while a command runs
        except KeyboardInterrupt:
            raise ImportError("initialization failed") from None

    def parser():
        p = argparse.ArgumentParser()
        p.set_defaults(func=command, verbose=False)
        return p

    exits = []
    monkeypatch.setattr(cli, "build_parser", parser)
    monkeypatch.setattr(cli.os, "_exit", lambda code: exits.append(code) or (_ for _ in ()).throw(SystemExit(code)))
    monkeypatch.setattr(cli, "_SIGINT", [False])
    saved = signal.getsignal(signal.SIGINT)
    try:
        with pytest.raises(SystemExit):
            cli.main([])
        assert exits == [130] and capsys.readouterr().err.strip() == "tlr: interrupted"
        monkeypatch.setattr(cli, "_SIGINT", [False])
        p = argparse.ArgumentParser()
        p.set_defaults(func=lambda a: (_ for _ in ()).throw(ImportError("no module named x")), verbose=False)
        monkeypatch.setattr(cli, "build_parser", lambda: p)
        with pytest.raises(ImportError):
            cli.main([])
    finally:
        signal.signal(signal.SIGINT, saved)
