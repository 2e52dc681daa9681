"""Dataset statistics: images, boxes per state, box heights, images without boxes."""

from __future__ import annotations

from collections import Counter
from dataclasses import dataclass

import numpy as np

from tlr.datasets.sample import Sample
from tlr.types import LightState

HEIGHT_BINS = (0, 8, 16, 32, 64, 128, 10**9)


@dataclass
class DatasetStats:
    images: int
    boxes: int
    dontcare: int
    per_state: dict[str, int]
    height_hist: dict[str, int]
    images_without_boxes: int
    splits: dict[str, int]

    def table(self) -> str:
        lines = [f"images               {self.images}", f"boxes                {self.boxes}",
                 f"don't-care boxes     {self.dontcare}", f"images without boxes {self.images_without_boxes}"]
        if self.splits:
            lines.append("images per split     " + ", ".join(f"{k} {v}" for k, v in sorted(self.splits.items())))
        lines.append("boxes per state:")
        lines += [f"  {k:<12} {v}" for k, v in self.per_state.items()]
        lines.append("box height (px):")
        peak = max(self.height_hist.values() or [1]) or 1
        lines += [f"  {k:<12} {v:>6} {'#' * int(round(30 * v / peak))}" for k, v in self.height_hist.items()]
        return "\n".join(lines)


def compute_stats(samples: list[Sample]) -> DatasetStats:
    """Counts per state; RED_YELLOW is counted as red (and listed separately as red_yellow)."""
    per_state: Counter[str] = Counter()
    ry = 0
    heights = []
    for s in samples:
        for st in s.states:
            state = LightState(int(st))
            if state is LightState.RED_YELLOW:
                ry += 1
                state = LightState.RED
            per_state[state.label] += 1
        heights += list(s.boxes[:, 3] - s.boxes[:, 1])
    ordered = {k: per_state[k] for k in ("green", "red", "yellow", "off") if per_state[k]}
    if ry:
        ordered["(red_yellow)"] = ry
    hist, _ = np.histogram(np.asarray(heights, np.float64), bins=HEIGHT_BINS)
    names = [f"{a}-{b}" if b < 10**9 else f">={a}" for a, b in zip(HEIGHT_BINS[:-1], HEIGHT_BINS[1:])]
    return DatasetStats(
        images=len(samples), boxes=sum(len(s.boxes) for s in samples),
        dontcare=sum(len(s.dontcare) for s in samples), per_state=ordered,
        height_hist={n: int(c) for n, c in zip(names, hist)},
        images_without_boxes=sum(1 for s in samples if len(s.boxes) == 0 and len(s.dontcare) == 0),
        splits=dict(Counter(s.split for s in samples if s.split)),
    )
