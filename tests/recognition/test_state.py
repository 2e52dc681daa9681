import numpy as np

from tlr.recognition.state import LightStateFilter, StateConfig
from tlr.types import LightState

RED, YELLOW, GREEN, OFF = (np.eye(4)[i] * 0.9 + 0.025 for i in range(4))


def feed(f, seq, fps=30.0, start=0.0):
    out = []
    for k, p in enumerate(seq):
        out.append(f.update(start + k / fps, p))
    return out


def test_single_frame_flicker_does_not_switch():
    f = LightStateFilter()
    out = feed(f, [RED] * 10 + [GREEN] + [RED] * 5)
    assert all(s is LightState.RED for s, _, _ in out)


def test_switch_after_consistent_evidence():
    f = LightStateFilter()
    out = feed(f, [GREEN] * 10 + [YELLOW] * 6)
    assert out[-1][0] is LightState.YELLOW and out[9][0] is LightState.GREEN


def test_green_is_left_on_the_first_clear_frame_but_entered_with_hysteresis():
    f = LightStateFilter()
    out = feed(f, [GREEN] * 10 + [YELLOW])
    assert out[-1][0] is LightState.YELLOW          # leaving GREEN: one clear frame
    f = LightStateFilter()
    out = feed(f, [RED] * 10 + [GREEN])
    assert out[-1][0] is LightState.RED             # entering GREEN: hysteresis
    f = LightStateFilter(StateConfig(leave_green_prob=1.1, green_min_confidence=0.35))
    assert feed(f, [GREEN] * 10 + [YELLOW])[-1][0] is LightState.GREEN   # the rule off (and green's own threshold)


def test_green_is_never_held_stale():
    c = StateConfig(green_hold_s=0.3, hold_s=1.0)
    f = LightStateFilter(c)
    feed(f, [GREEN] * 10)
    assert f.update(10 / 30 + 0.1, None)[0] is LightState.GREEN        # short dropout: held
    assert f.update(10 / 30 + 0.5, None)[0] is LightState.UNKNOWN      # past the green hold
    g = LightStateFilter(c)
    feed(g, [RED] * 10)
    assert g.update(10 / 30 + 0.5, None)[0] is LightState.RED          # red is held longer
    assert g.update(10 / 30 + 1.5, None)[0] is LightState.UNKNOWN


def test_no_green_after_dropout_when_last_seen_was_not_green():
    f = LightStateFilter()
    feed(f, [RED] * 10)
    states = [f.update(0.4 + k / 30, None)[0] for k in range(60)]
    assert LightState.GREEN not in states


def test_yellow_after_red_needs_more_evidence():
    f = LightStateFilter(StateConfig(yellow_after_red="hold_red", switch_frames=2))
    out = feed(f, [RED] * 10 + [YELLOW] * 4)
    assert f.state is LightState.RED and all(s is not LightState.YELLOW for s, _, _ in out)
    g = LightStateFilter(StateConfig(yellow_after_red="allow", switch_frames=2))
    assert feed(g, [RED] * 10 + [YELLOW] * 4)[-1][0] is LightState.YELLOW
    h = LightStateFilter(StateConfig(yellow_after_red="red_yellow", switch_frames=2))
    assert feed(h, [RED] * 10 + [YELLOW] * 4)[-1][0] is LightState.RED_YELLOW


def test_green_after_yellow_needs_more_evidence():
    """Yellow is followed by red (or by dark, flashing): a few frames read green there are a misreading."""
    f = LightStateFilter(StateConfig(green_after_yellow="hold", switch_frames=2))
    out = feed(f, [YELLOW] * 10 + [GREEN] * 4 + [YELLOW] * 3)
    assert all(s is not LightState.GREEN for s, _, _ in out)
    assert feed(f, [GREEN] * 8)[-1][0] is LightState.GREEN        # a green that lasts is reported
    g = LightStateFilter(StateConfig(green_after_yellow="allow", switch_frames=2))
    assert LightState.GREEN in [s for s, _, _ in feed(g, [YELLOW] * 10 + [GREEN] * 4)]
    h = LightStateFilter()                                          # flashing yellow, then a green misread
    out = feed(h, ([YELLOW] * 15 + [OFF] * 15) * 3 + [YELLOW] * 3 + [GREEN] * 3 + [YELLOW] * 9)
    assert all(s is not LightState.GREEN for s, _, _ in out)


def test_flashing_yellow_is_one_state_not_a_flicker():
    f = LightStateFilter()
    seq = ([YELLOW] * 15 + [OFF] * 15) * 4   # 1 Hz at 30 fps
    out = feed(f, seq)
    assert out[-1][1] and out[-1][0] is LightState.YELLOW
    late = out[75:]
    assert all(fl and s is LightState.YELLOW for s, fl, _ in late)


def test_a_flashing_yellow_that_turns_red_is_red_at_once():
    """Seen on a synthetic drive: a yellow reported flashing (its detections had gaps) stayed
    flashing yellow for 1.5 s after it turned red, until red outnumbered yellow in the 4 s window.
    A lit colour read steadily for 0.5 s that is not the one lit before starts the history afresh."""
    f = LightStateFilter()
    flashing = feed(f, ([YELLOW] * 15 + [OFF] * 15) * 3)
    assert flashing[-1][1] and f.state is LightState.YELLOW
    out = feed(f, [RED] * 45, start=3.0)
    assert not any(fl for _, fl, _ in out[15:]) and all(s is LightState.RED for s, _, _ in out[18:])
    off = LightStateFilter(StateConfig(flash_colour_change_s=0))   # switched off: the stale flashing yellow
    feed(off, ([YELLOW] * 15 + [OFF] * 15) * 3)
    assert any(fl and s is LightState.YELLOW for s, fl, _ in feed(off, [RED] * 45, start=3.0)[15:])
    # a single misread of another colour in a flashing red's lit phase does not end it
    g = LightStateFilter()
    phase = [RED] * 6 + [YELLOW] + [RED] * 8 + [OFF] * 15
    assert all(fl and s is LightState.RED for s, fl, _ in feed(g, phase * 5)[80:])


def test_blinking_green_is_never_flashing_green():
    f = LightStateFilter()
    out = feed(f, ([GREEN] * 15 + [OFF] * 15) * 4)
    assert not any(fl for _, fl, _ in out)


def test_slow_cycle_is_not_flashing():
    f = LightStateFilter()
    out = feed(f, [GREEN] * 90 + [OFF] * 90 + [GREEN] * 90)
    assert not any(fl for _, fl, _ in out)


def test_confidence_in_range():
    f = LightStateFilter()
    for s, _, c in feed(f, [RED] * 5 + [None] * 3 + [GREEN] * 5):
        assert 0.0 <= c <= 1.0


def test_first_sighting_reports_its_colour_and_weak_evidence_is_unknown():
    """The first observation replaces the uniform prior, and UNKNOWN comes from weak colour
    evidence, not from the tracker's confidence (which only scales the reported confidence)."""
    f = LightStateFilter()
    st, _, conf = f.update(0.0, np.array([0.05, 0.5, 0.25, 0.2]), seen_confidence=0.8)
    assert st is LightState.YELLOW and abs(conf - 0.4) < 1e-6
    g = LightStateFilter()
    st, _, _ = g.update(0.0, np.array([0.3, 0.25, 0.25, 0.2]), seen_confidence=1.0)
    assert st is LightState.UNKNOWN


def test_a_dark_head_with_lit_looking_blips_is_not_flashing():
    """An OFF head whose classifier reads yellow on 2 frames about once a second (seen on a
    synthetic drive) alternates 'lit' and dark in the flashing band, but a flashing lamp is lit
    for a good part of each period: this one is OFF, not flashing yellow."""
    f = LightStateFilter()
    out = feed(f, ([YELLOW] * 2 + [OFF] * 28) * 5)
    assert not any(fl for _, fl, _ in out)
    assert out[-1][0] is LightState.OFF


def test_green_needs_clearer_evidence_than_red():
    """A smoothed probability of 0.5 is enough to report RED but not GREEN (a wrong GREEN is the
    worst error: a classifier unsure between green and the rest must say UNKNOWN)."""
    unsure_green = np.array([0.2, 0.2, 0.5, 0.1])
    unsure_red = np.array([0.5, 0.2, 0.2, 0.1])
    for probs, expected in ((unsure_green, LightState.UNKNOWN), (unsure_red, LightState.RED)):
        f = LightStateFilter()
        for i in range(10):
            state, _, _ = f.update(i / 30, probs)
        assert state is expected
    f = LightStateFilter()
    for i in range(10):
        state, _, _ = f.update(i / 30, np.array([0.05, 0.05, 0.85, 0.05]))
    assert state is LightState.GREEN


def test_flashing_survives_misread_frames():
    """A flashing yellow lamp whose dark phase is misread green on single frames and whose lit
    phase is misread off on one (as the classifier does on a distant head) is still one
    flashing state: one-frame runs are misreadings, not phases."""
    phase = [YELLOW] * 7 + [OFF] + [YELLOW] * 7 + [OFF] * 5 + [GREEN] + [OFF] * 4 + [GREEN] + [OFF] * 4
    out = feed(LightStateFilter(), phase * 5)
    assert all(fl and s is LightState.YELLOW for s, fl, _ in out[80:])


def test_red_with_amber_is_reported_red_yellow_by_the_classifiers_share():
    f = LightStateFilter()
    out = [f.update(k / 30, RED, 1.0, 0.0) for k in range(6)]          # red alone
    assert all(s is LightState.RED for s, _, _ in out)
    out = [f.update((6 + k) / 30, RED, 1.0, 0.9) for k in range(6)]    # amber lit beside it
    assert out[-1][0] is LightState.RED_YELLOW and out[0][0] is LightState.RED   # smoothed, not one frame
    assert f.update(13 / 30, None)[0] is LightState.RED_YELLOW        # held while unseen, as it was
    out = [f.update((14 + k) / 30, GREEN, 1.0, 0.9) for k in range(6)]
    assert out[-1][0] is LightState.GREEN                              # the share is about reds only
    g = LightStateFilter(StateConfig(red_yellow_share=1.5))            # switched off
    assert all(g.update(k / 30, RED, 1.0, 0.95)[0] is LightState.RED for k in range(10))
    h = LightStateFilter()                                             # a four-class classifier: no share
    assert all(h.update(k / 30, RED)[0] is LightState.RED for k in range(10))


def test_a_new_green_waits_for_its_confirmation_frames():
    f = LightStateFilter(StateConfig(green_confirm_frames=3))
    out = feed(f, [GREEN, GREEN, OFF, GREEN, GREEN, GREEN, GREEN])
    assert [s for s, _, _ in out[:5]] == [LightState.UNKNOWN] * 5     # a run of two broken by a dark frame
    assert out[5][0] is LightState.GREEN and out[6][0] is LightState.GREEN
    f = LightStateFilter(StateConfig(green_confirm_frames=3))
    assert feed(f, [RED])[0][0] is LightState.RED                     # other colours are reported at once


def _flashing_with_gaps(config: StateConfig, gaps: dict[int, int]) -> list[bool]:
    """A yellow flashing at 1 Hz (lit 0.5 s, dark 0.5 s, 30 fps) for 5 s; ``gaps``: first frame ->
    frames in which the light is not seen at all (its track lost, then resumed: ``note_dark``).
    Returns, per seen frame, whether it is reported flashing."""
    f = LightStateFilter(config)
    out, k = [], 0
    while k < 150:
        if k in gaps:
            f.note_dark(k / 30, (k + gaps[k]) / 30 - 1e-3)
            k += gaps[k]
            continue
        out.append(f.update(k / 30, YELLOW if (k // 15) % 2 == 0 else OFF)[1])
        k += 1
    return out


def test_a_short_unseen_gap_inside_a_lit_phase_does_not_split_it():
    """Seen on flashing seed 33: the detector missed a 9 px flashing yellow for 3 frames of a lit
    phase, its track was resumed, and the gap counted as a dark phase split that lit phase in two,
    halving the lit time the flashing test asks for. A gap shorter than a dark phase can be at
    flash_max_hz is not a phase; a long gap (the lamp dark and undetected) still is."""
    # every lit phase from the second on is missed for 3 frames in its middle (0.1 s)
    short = {30 * c + 6: 3 for c in range(1, 5)}
    phase = _flashing_with_gaps(StateConfig(), short)
    always = _flashing_with_gaps(StateConfig(flash_unseen_dark="always"), short)
    plain = _flashing_with_gaps(StateConfig(), {})
    onset = plain.index(True)
    assert all(plain[onset:]) and all(phase[onset:])     # from the same frame on (3 earlier frames were unseen)
    assert not all(always[-30:])                         # split lit phases: too little lit time, flashing lost
    # the whole dark phase missed (the detector blind in it): 0.5 s gaps are dark phases, flashing is kept
    blind = _flashing_with_gaps(StateConfig(), {30 * c + 15: 15 for c in range(5)})
    assert sum(blind[-30:]) >= 25


def test_a_lit_run_as_long_as_a_phase_is_a_phase_at_30_fps():
    """Three frames at 30 fps last flash_min_phase_s (0.1 s) to the frame, but in floating point
    2/30 + 1/30 came out under 0.1, so every 3-frame lit run was merged away as a misreading
    (flashing seeds 32 and 33 with the real detector: flashing on 70 % and 33 % of the frames,
    95 % and 100 % once such runs count)."""
    for start in (0, 2, 3, 6):   # where the runs fall on the frame clock decides the rounding (2 and 6 failed)
        f = LightStateFilter(StateConfig(flash_min_lit_share=0.05))
        out = feed(f, [OFF] * start + ([YELLOW] * 3 + [OFF] * 27) * 4)
        assert out[-1][1] and f.state is LightState.YELLOW, start
    f = LightStateFilter(StateConfig(flash_min_lit_share=0.05))
    out = feed(f, ([YELLOW] * 2 + [OFF] * 28) * 4)              # two frames: still a misreading, OFF
    assert not any(fl for _, fl, _ in out)


def _feed_with_gaps(reads: dict[int, np.ndarray]) -> tuple[list[bool], LightStateFilter]:
    """``reads``: frame -> reading; between two frames read, the light is not seen (its track lost,
    then resumed: ``note_dark``). Returns whether each frame read is reported flashing."""
    f = LightStateFilter()
    out, last = [], None
    for k in sorted(reads):
        if last is not None and k > last + 1:
            f.note_dark((last + 1) / 30, k / 30 - 1e-3)
        out.append(f.update(k / 30, reads[k])[1])
        last = k
    return out, f


def test_a_whole_lit_phase_lost_in_a_gap_does_not_halve_the_lit_share():
    """Seen on flashing seed 31: a 7 px red's track was lost for 1.7 s and resumed; the gap hid a
    whole lit phase, so the lit starts on either side of it were two periods apart and the lit
    phases looked like a sixth of the period: red, never flashing. The lit share is of the lit and
    dark time (lit 1/3 here), a dark phase read dark counting its dark frames, not the gap inside it.
    And a flashing lamp shows one colour in every lit phase: seen on synthetic seed 22, a red head
    read yellow and red for 12 frames, lost for 1.8 s, then turning green, is not a flashing yellow
    (its two lit runs, either side of a gap, show two colours)."""
    # lit 10 frames, dark 20 (1 Hz at 30 fps); lost from mid-dark of cycle 1 to mid-dark of cycle 2
    out, f = _feed_with_gaps({k: RED if k % 30 < 10 else OFF for k in range(150) if not 45 <= k < 85})
    assert all(out[-20:]) and f.state is LightState.RED
    # seed 22's history: seen red, lost; read yellow and red for 12 frames, lost 1.8 s; green
    reads = {k: RED for k in range(4)} | {k: YELLOW if k < 75 or k in (76, 77) else RED for k in range(69, 81)}
    reads |= {k: GREEN for k in range(135, 150)}
    out, _ = _feed_with_gaps(reads)
    assert not any(out)
