"""Temporal state logic for one tracked light: smoothing and hysteresis, a short hold across
dropouts that never keeps a stale GREEN, the yellow-after-red rule, flashing detection, and a
confidence for what is reported.

Per frame the light gets either an observation (class probabilities red, yellow, green, off
from ``colour.light_colour``) or nothing (not seen this frame). ``update`` returns
``(state, flashing, confidence)``.
"""

from __future__ import annotations

from collections import deque
from dataclasses import dataclass

import numpy as np

from tlr.config import require
from tlr.errors import TlrError
from tlr.types import LightState

_CLASS_STATE = (LightState.RED, LightState.YELLOW, LightState.GREEN, LightState.OFF)
_UNSEEN = 4   # the flashing history's mark of a gap with no reading (note_dark): dark, or a missed lit frame


@dataclass(frozen=True)
class StateConfig:
    smoothing: float = 0.5           # EMA weight of the newest observation
    switch_margin: float = 0.1       # hysteresis: the new state's smoothed probability must lead by this
    switch_frames: int = 2           # ... for this many observed frames in a row
    hold_s: float = 1.0              # a RED/YELLOW/OFF light unseen this long becomes UNKNOWN
    green_hold_s: float = 0.3        # a GREEN light unseen this long becomes UNKNOWN (never a stale GREEN)
    yellow_after_red: str = "hold_red"   # "hold_red": RED -> YELLOW needs 3x the evidence; "red_yellow":
                                         # report RED_YELLOW; "allow": no rule
    green_after_yellow: str = "hold"     # "hold": YELLOW (steady or flashing) -> GREEN needs 3x the evidence
                                         # (yellow is followed by red, or by dark in a flashing cycle: a green
                                         # read there is a misreading; synthetic flashing seed 32); "allow": no rule
    flash_window_s: float = 4.0      # history examined for flashing
    flash_min_hz: float = 0.4        # lit/dark alternation frequency band reported as flashing
    flash_max_hz: float = 2.5
    flash_min_cycles: int = 2        # full dark-lit cycles needed in the window
    flash_min_lit_share: float = 0.25  # lit phases must last this share of the lit and dark time (a dark
                                       # phase read dark counts its dark frames, not a gap inside it)
    flash_min_phase_s: float = 0.1   # shorter lit or dark runs inside the history are misreadings, not phases
                                     # (a lamp flashing at up to flash_max_hz is lit and dark 0.2 s each)
    flash_unseen_dark: str = "phase"  # a gap in which the light was not seen at all (its track lost, then
                                     # resumed: ``note_dark``) counts as dark ... "phase": only if it is as long
                                     # as a dark phase can be at flash_max_hz (1 / (2 x flash_max_hz), 0.2 s):
                                     # a shorter one is a detector's miss inside a lit phase, which would split it
                                     # in two (synthetic flashing seed 33: flashing from 9.5 s, not 8.8 s);
                                     # "always": every gap is dark
    flash_colour_change_s: float = 0.5   # a lit colour read on every frame for this long (no dark reading) that
                                     # is not the one lit before starts the flashing history afresh: a flashing
                                     # yellow that turns steady red is red after this, not when red outnumbers
                                     # yellow in the window (synthetic seed 23; docs/pipeline.md); 0: never
    min_confidence: float = 0.35     # the state's smoothed probability below this: UNKNOWN
    green_min_confidence: float = 0.6   # ... for GREEN, this: a permissive state needs clearer evidence
    green_confirm_frames: int = 3    # a light first reported (or reported again after UNKNOWN) as GREEN only
                                     # after this many observed frames in a row read green
    red_yellow_share: float = 0.5    # a RED whose state classifier reads red+amber in at least this share
                                     # of its red (smoothed; a classifier with that class) is reported
                                     # RED_YELLOW; above 1: never
    leave_green_prob: float = 0.6    # a GREEN switches at once on one frame whose most likely class is
                                     # another at this probability (leaving GREEN is the safe direction);
                                     # 1.0 or more: the usual hysteresis

    def validate(self) -> None:
        require(self, yellow_after_red=("hold_red", "red_yellow", "allow"), green_after_yellow=("hold", "allow"),
                flash_unseen_dark=("phase", "always"), smoothing="0..1", switch_margin=">=0",
                switch_frames=">=1", hold_s=">=0", green_hold_s=">=0", flash_window_s=">0", flash_min_hz=">0",
                flash_max_hz=">0", flash_min_cycles=">=1", flash_min_lit_share="0..1", flash_min_phase_s=">=0",
                flash_colour_change_s=">=0",
                min_confidence="0..1", green_min_confidence="0..1", green_confirm_frames=">=1", leave_green_prob=">=0", red_yellow_share=">=0")
        if self.flash_min_hz >= self.flash_max_hz:
            raise TlrError(f"flash_min_hz: must be below flash_max_hz ({self.flash_max_hz:g}); found {self.flash_min_hz:g}")


class LightStateFilter:
    """One light's temporal state. ``t`` is the frame's timestamp in seconds."""

    def __init__(self, config: StateConfig = StateConfig()):
        config.validate()
        self.cfg = config
        self.probs: np.ndarray | None = None   # smoothed class probabilities; None until observed
        self.state = LightState.UNKNOWN
        self.flashing = False
        self._pending: int | None = None
        self._pending_frames = 0
        self._green_run = 0                     # observed frames in a row whose reading is green
        self._last_seen: float | None = None
        self._history: deque[tuple[float, int]] = deque()   # (t, lit class or OFF) per observed frame, and
                                                             # (t, UNSEEN) at both ends of a gap (note_dark)
        self.red_yellow: float | None = None   # smoothed share of red+amber in the classifier's red
        self._lit_run: tuple[int, float] | None = None   # (lit class, time of its first reading in a row)
        self._lit_colour: int | None = None     # the last lit class read steadily for flash_colour_change_s, or flashing

    # -- flashing ------------------------------------------------------------------------
    def _flash(self, t: float) -> int | None:
        """The lit class if the recent history alternates lit/dark in the flashing band."""
        c = self.cfg
        while self._history and self._history[0][0] < t - c.flash_window_s:
            self._history.popleft()
        if len(self._history) < 4:
            return None
        segments = []  # (is_lit, start, end, readings in it: 0 where it is only a gap, readings per lit class)
        for ts, k in self._history:
            lit = k not in (3, _UNSEEN)
            if not (segments and segments[-1][0] == lit):
                segments.append([lit, ts, ts, 0, [0, 0, 0]])
            segments[-1][2] = ts
            segments[-1][3] += int(k != _UNSEEN)
            if lit:
                segments[-1][4][k] += 1
        if len(segments) < 2 * c.flash_min_cycles:   # a steady light (merging only removes runs)
            return None
        dt = float(np.median(np.diff([ts for ts, _ in self._history])))
        # a run shorter than a phase can be, between two runs of the other kind, is a misread
        # frame or two (a dark lamp read green, a lit one read off), not a phase: merged away;
        # so is a gap with no reading shorter than a dark phase can be (flash_unseen_dark)
        unseen_min = 0.5 / c.flash_max_hz if c.flash_unseen_dark == "phase" else 0.0
        i = 1
        while i < len(segments) - 1:
            length = segments[i][2] - segments[i][1] + dt + 1e-6   # a run exactly that long is a phase
            if length < c.flash_min_phase_s or (not segments[i][3] and length < unseen_min):
                segments[i - 1][2] = segments[i + 1][2]
                segments[i - 1][3] += segments[i][3] + segments[i + 1][3]
                segments[i - 1][4] = [a + b + d for a, b, d in zip(*(seg[4] for seg in segments[i - 1:i + 2]))]
                del segments[i:i + 2]
                i = max(1, i - 1)
            else:
                i += 1
        lit_segments = [s for s in segments if s[0]]
        dark_segments = [s for s in segments if not s[0]]
        cycles = min(len(lit_segments), len(dark_segments))
        if cycles < c.flash_min_cycles:
            return None
        starts = [s[1] for s in lit_segments]
        if len(starts) < 2:
            return None
        period = float(np.median(np.diff(starts)))
        if period <= 0 or not (c.flash_min_hz <= 1.0 / period <= c.flash_max_hz):
            return None
        # a flashing lamp is lit for a good part of each period; a dark (off) head whose
        # classifier reads a lit colour on a frame or two now and then is not flashing. The share
        # is of the lit time and the dark time, not of the period the lit starts suggest: a gap in
        # which the track was lost can hide a whole lit phase, and then the lit starts on either
        # side of it are two periods apart (synthetic flashing seed 31: a 7 px red resumed after
        # 1.7 s). So a dark phase that was read dark counts the frames read dark, not the gap
        # inside it; one that is only a gap counts whole (nothing says it hid a lit phase)
        lit_time = float(sum(s[2] - s[1] + dt for s in lit_segments))
        dark_time = float(sum(dt * s[3] if s[3] else s[2] - s[1] + dt for s in dark_segments))
        if lit_time < c.flash_min_lit_share * (lit_time + dark_time):
            return None
        counts = np.sum([seg[4] for seg in segments], axis=0)
        lit = int(np.argmax(counts))
        # a flashing lamp shows one colour in every lit phase: flash_min_cycles of them must read
        # mostly that colour (synthetic seed 22: a red head read yellow and red, lost for 1.8 s and
        # seen again turning green, is two lit runs of two colours either side of a gap, not a
        # flashing yellow)
        if sum(int(np.argmax(seg[4])) == lit for seg in lit_segments) < c.flash_min_cycles:   # each has a lit reading
            return None
        # only yellow and red are flashing signals; a green that blinks is not reported as such
        # (and never as a flashing GREEN: a stale permissive colour is the worst error)
        return lit if lit in (0, 1) else None

    def _note_lit(self, t: float, obs: int) -> None:
        """Follow the run of readings of one lit colour; one read on every frame for
        ``flash_colour_change_s`` that is not the one lit (or flashing) before starts the flashing
        history afresh: what flashed then is not this light's signal now."""
        if obs == 3:
            self._lit_run = None
            return
        if self._lit_run is None or self._lit_run[0] != obs:
            self._lit_run = (obs, t)
        c = self.cfg
        if c.flash_colour_change_s <= 0 or t - self._lit_run[1] < c.flash_colour_change_s or self._lit_colour == obs:
            return
        if self._lit_colour is not None:
            while self._history and self._history[0][0] < self._lit_run[1]:
                self._history.popleft()
        self._lit_colour = obs

    def note_dark(self, t_from: float, t_to: float) -> None:
        """The light was not followed from ``t_from`` to ``t_to`` and is seen again at the same
        place: the gap enters the history as dark (its track was lost because the lamps went
        dark), so a flashing cycle whose dark phases the detector missed is still one history."""
        if t_to > t_from:
            self._history.append((t_from, _UNSEEN))
            self._history.append((t_to, _UNSEEN))

    # -- the update ----------------------------------------------------------------------
    def _shown(self, state: LightState) -> LightState:
        """RED shown as RED_YELLOW where the classifier sees the amber lamp lit beside the red."""
        if state is LightState.RED and self.red_yellow is not None and self.red_yellow >= self.cfg.red_yellow_share:
            return LightState.RED_YELLOW
        return state

    def update(self, t: float, probs: np.ndarray | None, seen_confidence: float = 1.0,
               red_yellow: float | None = None, green_confirm_frames: int | None = None) -> tuple[LightState, bool, float]:
        """``red_yellow``: the state classifier's share of red+amber in its red this frame (a
        classifier with that class), else None. ``green_confirm_frames``: instead of the config's
        (a light reported from one frame's detection, which no track confirms: 1)."""
        c = self.cfg
        if probs is None:  # not seen: hold, then UNKNOWN; a GREEN is held only briefly
            if self._last_seen is None:
                return LightState.UNKNOWN, False, 0.0
            gap = t - self._last_seen
            limit = c.green_hold_s if self.state is LightState.GREEN else c.hold_s
            if gap > limit:
                self.state, self.flashing = LightState.UNKNOWN, False
                self.probs, self.red_yellow = None, None
                self._pending, self._pending_frames, self._green_run = None, 0, 0
                return LightState.UNKNOWN, False, 0.0
            conf = self._state_probability() * (1 - gap / limit) if self.state is not LightState.UNKNOWN else 0.0
            return self._shown(self.state), self.flashing, conf
        probs = np.asarray(probs, np.float64)
        self._last_seen = t
        if red_yellow is not None:
            self.red_yellow = float(red_yellow) if self.red_yellow is None else \
                (1 - c.smoothing) * self.red_yellow + c.smoothing * float(red_yellow)
        # the first observation (ever, or after the hold ran out) is the estimate: no uniform prior
        self.probs = probs.copy() if self.probs is None else (1 - c.smoothing) * self.probs + c.smoothing * probs
        obs = int(np.argmax(probs))
        self._note_lit(t, obs)
        self._history.append((t, obs))
        self._green_run = self._green_run + 1 if obs == 2 else 0
        # 1. flashing: a lamp alternating lit/dark is one state, not a flicker of states
        lit = self._flash(t)
        if lit is not None:
            self.state, self.flashing = _CLASS_STATE[lit], True
            self._lit_colour = lit
            self._pending, self._pending_frames = None, 0
            conf = float(min(1.0, self.probs[lit] + self.probs[3])) * seen_confidence
            return self.state, True, conf
        self.flashing = False
        # 2. leaving GREEN needs one clear frame: a stale permissive colour is the worst error
        if self.state is LightState.GREEN and obs != 2 and probs[obs] >= c.leave_green_prob:
            self.state, self.probs = _CLASS_STATE[obs], probs.copy()
            self._pending, self._pending_frames = None, 0
        # 3. hysteresis on the smoothed probabilities
        best = int(np.argmax(self.probs))
        if self.state is LightState.UNKNOWN:
            need = c.green_confirm_frames if green_confirm_frames is None else green_confirm_frames
            if best == 2 and self._green_run < need:   # a new GREEN waits for confirmation
                return LightState.UNKNOWN, False, float(self.probs[2]) * seen_confidence
            self.state = _CLASS_STATE[best]
        else:
            cur = self._index(self.state)
            if best != cur and self.probs[best] - self.probs[cur] > c.switch_margin:
                self._pending_frames = self._pending_frames + 1 if self._pending == best else 1
                self._pending = best
                target, need = _CLASS_STATE[best], c.switch_frames
                if self.state in (LightState.RED, LightState.RED_YELLOW) and best == 1:
                    # 4. yellow after red: physically implausible alone (red is followed by
                    #    green or red+yellow), so it needs more evidence or means red+yellow
                    if c.yellow_after_red == "hold_red":
                        need = 3 * c.switch_frames
                    elif c.yellow_after_red == "red_yellow":
                        target = LightState.RED_YELLOW
                elif self.state is LightState.YELLOW and best == 2 and c.green_after_yellow == "hold":
                    # 5. green after yellow: implausible alike (the permissive direction)
                    need = 3 * c.switch_frames
                if self._pending_frames >= need:
                    self.state = target
                    self._pending, self._pending_frames = None, 0
            else:
                self._pending, self._pending_frames = None, 0
        # UNKNOWN when the colour evidence is weak; the tracker's confidence already decided
        # that the light is seen, so it scales the reported confidence but does not count twice
        p = self._state_probability()
        conf = p * seen_confidence
        if p < (c.green_min_confidence if self.state is LightState.GREEN else c.min_confidence):
            return LightState.UNKNOWN, False, conf
        return self._shown(self.state), False, conf

    def _state_probability(self) -> float:
        if self.state is LightState.RED_YELLOW:  # both lamps lit: either class is evidence
            return float(min(1.0, self.probs[0] + self.probs[1]))
        return float(self.probs[self._index(self.state)])

    @staticmethod
    def _index(state: LightState) -> int:
        return 0 if state in (LightState.RED, LightState.RED_YELLOW) else int(state) if int(state) < 4 else 3
