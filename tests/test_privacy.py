"""Nothing phones home: a run opens no socket and OpenVINO's telemetry writes nothing."""

import json
import os
import subprocess
import sys
from pathlib import Path

import pytest

FIXTURE = Path(__file__).parent / "fixtures" / "fx_scene.png"

PROBE = r"""
import json, sys
events = []
sys.addaudithook(lambda ev, args: events.append(ev) if ev.startswith("socket.") and ev != "socket.__new__" else None)
from tlr.cli import main
try:
    main(sys.argv[1:])
except SystemExit:
    pass
print(json.dumps(events))
"""


def test_a_detect_run_opens_no_socket_and_writes_no_telemetry(tmp_path):
    pytest.importorskip("openvino")
    env = {k: v for k, v in os.environ.items() if k != "OPENVINO_TELEMETRY_OPTOUT"}
    env["HOME"] = str(tmp_path / "home")
    (tmp_path / "home").mkdir()
    r = subprocess.run([sys.executable, "-c", PROBE, "detect", str(FIXTURE), "--out", str(tmp_path / "out"),
                        "--backend", "openvino"], capture_output=True, text=True, env=env, timeout=300)
    assert r.returncode == 0, r.stderr
    events = json.loads(r.stdout.strip().splitlines()[-1])
    assert events == [], events
    assert not (tmp_path / "home" / "intel").exists(), list((tmp_path / "home").rglob("*"))
    assert (tmp_path / "out" / "detections.json").exists()
