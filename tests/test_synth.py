import numpy as np
import pytest

from tlr.datasets import read_dataset
from tlr.errors import TlrError
from tlr.io.files import read_image
from tlr.synth.generator import SynthConfig, generate, write_synth
from tlr.synth.heads import HeadStyle, render_head
from tlr.types import LightState


def test_deterministic_for_a_seed():
    cfg = SynthConfig(width=320, height=180, frames=5, seed=3)
    a = list(generate(cfg))
    b = list(generate(cfg))
    for fa, fb in zip(a, b):
        assert np.array_equal(fa[1], fb[1]) and fa[2] == fb[2]
    c = list(generate(SynthConfig(width=320, height=180, frames=5, seed=4)))
    assert not np.array_equal(a[0][1], c[0][1])


def test_lit_lamp_has_the_state_colour():
    for state, channel in ((LightState.RED, 2), (LightState.GREEN, 1)):
        layers = render_head(HeadStyle(glow=0.0), state, 60)
        x1, y1, x2, y2 = (int(v) for v in layers.box)
        third = (y2 - y1) // 3
        region = layers.colour[y1:y1 + third] if state is LightState.RED else layers.colour[y2 - third:y2]
        assert region[..., channel].max() > 200
    off = render_head(HeadStyle(glow=0.0), LightState.OFF, 60)
    assert off.colour.max() < 120 and off.glow.max() == 0


def test_head_size_matches_request():
    for h in (4, 20, 150):
        x1, y1, x2, y2 = render_head(HeadStyle(), LightState.RED, h).box
        assert y2 - y1 == pytest.approx(h, rel=0.1, abs=1.0)


def test_box_covers_the_back_plate():
    """Real datasets box the whole head; the synthetic box must take in the back plate too."""
    for plate in (False, True):
        layers = render_head(HeadStyle(plate=plate, glow=0.0), LightState.OFF, 80)
        x1, y1, x2, y2 = layers.box
        opaque = np.argwhere(layers.alpha > 0.5)
        (oy1, ox1), (oy2, ox2) = opaque.min(0), opaque.max(0) + 1
        assert (x1, y1, x2, y2) == pytest.approx((ox1, oy1, ox2, oy2), abs=1.5)


def test_sequence_tracks_states_and_flashing():
    cfg = SynthConfig(width=640, height=360, frames=120, seed=5, flashing_prob=1.0)
    frames = list(generate(cfg))
    ids = [t for f in frames for t in f[4]]
    assert ids, "a sequence must contain visible lights"
    flashing = [fl for f in frames for fl in f[5]]
    assert all(flashing)
    states = {s for f in frames for s in f[3]}
    assert LightState.OFF in states and (LightState.YELLOW in states or LightState.RED in states)
    for f in frames:  # boxes inside the frame
        for x1, y1, x2, y2 in f[2]:
            assert 0 <= x1 < x2 <= 640 and 0 <= y1 < y2 <= 360


def test_write_synth_outputs(tmp_path):
    samples = write_synth(SynthConfig(width=320, height=180, frames=4, seed=1, mode="stills"), tmp_path / "s", video=True)
    assert (tmp_path / "s" / "video.mp4").stat().st_size > 0
    back = read_dataset(tmp_path / "s" / "labels.csv")
    assert len(back) == 4 and read_image(back[0].image).shape == (180, 320, 3)
    assert sum(len(s.boxes) for s in back) == sum(len(s.boxes) for s in samples)
    assert not list((tmp_path / "s").glob(".synth-tmp*"))


@pytest.mark.parametrize("kw, message", [({"frames": 0}, "frames"), ({"width": 8}, "frame size"),
                                         ({"flashing_prob": 2.0}, "probability"), ({"mode": "x"}, "mode")])
def test_impossible_parameters(kw, message):
    with pytest.raises(TlrError, match=message):
        SynthConfig(**kw).validate()


def test_labels_say_what_a_head_shows():
    """A two-lamp head has no amber lamp: it shows red (and is labelled red) through the amber
    interval, never a dark head under an amber label; a flashing light's label names its lit
    colour in the dark phase too."""
    from tlr.synth.world import Controller

    two = HeadStyle(lamps=2)
    assert two.shown(LightState.YELLOW) is LightState.RED and two.shown(LightState.GREEN) is LightState.GREEN
    assert HeadStyle(lamps=3).shown(LightState.YELLOW) is LightState.YELLOW
    c = Controller(green_s=1, yellow_s=1, red_s=1, red_yellow_s=0, offset_s=0, flashing=LightState.RED, flash_period_s=1.0)
    assert c.state(0.1) == (LightState.RED, True) and c.state(0.6) == (LightState.OFF, True)


def test_flashing_labels_name_the_lit_colour(tmp_path):
    """One label per flashing light across its lit and dark phases, naming the colour it shows lit
    (a flashing red light's dark frames were once labelled flashing yellow)."""
    samples = write_synth(SynthConfig(width=640, height=360, frames=60, seed=3, flashing_prob=1.0), tmp_path / "s")
    by_track: dict[int, set] = {}
    for s in samples:
        for j in range(len(s.boxes)):
            if s.flashing[j]:
                orig = s.orig_labels[j]
                by_track.setdefault(int(s.track_ids[j]), set()).add(orig)
                assert s.states[j] in (LightState.OFF, LightState[orig.removeprefix("flashing_").upper()]), (s.states[j], orig)
    assert by_track, "no flashing light in the clip"
    assert all(len(labels) == 1 for labels in by_track.values()), by_track
    assert {"flashing_red", "flashing_yellow"} <= set().union(*by_track.values())
    assert len(read_dataset(tmp_path / "s" / "labels.csv")) == 60
