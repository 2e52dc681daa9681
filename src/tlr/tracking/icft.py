"""ICFT for one target: the particle filter of method.md section 3, step by step.

    f = ICFT(frame0, box0, config=ICFTConfig(), rng=np.random.default_rng(0))
    for frame in frames:
        box, confidence = f.update(frame)

Grey-scale frames (H, W) are converted to BGR (hue is then 0 and the colour channel carries no
information: use ``channels=("lbp",)`` for such video). Frames must keep one size.
"""

from __future__ import annotations

from dataclasses import dataclass, field

import cv2
import numpy as np

from tlr.boxes import xyxy_to_cxcywh
from tlr.errors import TlrError
from tlr.tracking import particle_filter as pf
from tlr.tracking.features import (ChannelFeatures, FeatureConfig, bhattacharyya, compute_features, parse_channels,
                                   patch_shape)
from tlr.tracking.features_fast import compute_features_fast, icft_step


@dataclass(frozen=True)
class ICFTConfig:
    """Every constant of the filter. Position noise is a fraction of the box height per frame;
    scale noise is relative."""

    n_particles: int = 100
    channels: tuple[str, ...] = ("hsv", "lbp")
    a1: float = 2.0                    # AR(2) coefficients: s_t = a1 s_{t-1} + a2 s_{t-2} + b N(0, Sigma)
    a2: float = -1.0
    b: float = 1.0
    init_sigma_pos: float = 0.1        # Gaussian initialisation, fraction of box height
    init_sigma_scale: float = 0.05
    motion_sigma_pos: float = 0.12     # Sigma of the transition, fraction of box height per frame
    motion_sigma_scale: float = 0.02
    resample_sigma_pos: float = 0.03   # diversity noise after resampling
    resample_sigma_scale: float = 0.01
    sigma_colour: float = 0.15         # likelihood width on (1 - rho) for the H and S histograms
    sigma_texture: float = 0.15        # ... for the LBP histograms
    sigma_hog: float = 0.15            # ... for the HOG histograms
    sigma_distance: float = 1.5        # distance weight width, in box heights
    sigma_scale: float = 0.05          # scale weight width on log(a / a_prev) (ours; 0 disables)
    min_box_px: float = 3.0            # a smaller initial box is refused
    template_rate: float = 0.5         # blend of the template towards a correcting detection's features
    fast: bool = True                  # compiled (numba) filter step and histograms; False: the numpy reference
    features: FeatureConfig = field(default_factory=FeatureConfig)

    def validate(self) -> None:
        if self.n_particles < 2:
            raise TlrError(f"n_particles must be >= 2, got {self.n_particles}")
        parse_channels("+".join(self.channels))
        for name in ("sigma_colour", "sigma_texture", "sigma_hog", "sigma_distance"):
            if getattr(self, name) <= 0:
                raise TlrError(f"{name} must be > 0, got {getattr(self, name)}")


def _as_bgr(frame: np.ndarray) -> np.ndarray:
    if frame.ndim == 2:
        return cv2.cvtColor(frame, cv2.COLOR_GRAY2BGR)
    if frame.ndim != 3 or frame.shape[2] != 3 or frame.dtype != np.uint8:
        raise TlrError(f"frames must be BGR uint8 (H, W, 3) or grey (H, W), got {frame.dtype} {frame.shape}")
    return frame


def check_box(box: np.ndarray, frame_shape: tuple[int, ...], min_px: float) -> np.ndarray:
    box = np.asarray(box, np.float64).reshape(-1)
    if box.shape != (4,) or not np.all(np.isfinite(box)):
        raise TlrError(f"initial box must be 4 finite numbers (x1, y1, x2, y2), got {box.tolist()}")
    x1, y1, x2, y2 = box
    H, W = frame_shape[:2]
    if x2 <= x1 or y2 <= y1:
        raise TlrError(f"initial box {box.tolist()} is empty")
    if x2 <= 0 or y2 <= 0 or x1 >= W or y1 >= H:
        raise TlrError(f"initial box {box.tolist()} lies outside the {W}x{H} frame")
    if max(x2 - x1, y2 - y1) < min_px:
        raise TlrError(f"initial box {box.tolist()} is smaller than {min_px} px, too small to track")
    return box


class ICFT:
    """One target's particle filter. ``rng`` supplies all randomness."""

    def __init__(self, frame: np.ndarray, box: np.ndarray, *, config: ICFTConfig = ICFTConfig(),
                 rng: np.random.Generator, at: np.ndarray | None = None, velocity: tuple[float, float] = (0.0, 0.0)):
        """The template comes from ``box`` in ``frame``; the particles start at ``at`` (default
        ``box``: elsewhere when the box was found on an older frame) moving by ``velocity``
        (x, y pixels per frame)."""
        config.validate()
        frame = _as_bgr(frame)
        self.cfg, self.rng = config, rng
        self.channels = parse_channels("+".join(config.channels))
        # one compiled call a step (numba) where the channels allow it; else the numpy steps below
        self._compiled = config.fast and "hog" not in self.channels
        self._q_sqrt = None   # the template's histograms' square roots, for the compiled step
        c = config
        self._params = np.array([c.a1, c.a2, c.b, c.motion_sigma_pos, c.motion_sigma_scale, c.resample_sigma_pos,
                                 c.resample_sigma_scale, c.sigma_colour, c.sigma_texture, c.sigma_distance,
                                 c.sigma_scale], np.float64)
        self.frame_shape = frame.shape
        box = check_box(box, frame.shape, config.min_box_px)
        cx, cy, w, h = xyxy_to_cxcywh(box[None])[0]
        self.patch = patch_shape(config.features, w, h)
        self.template = self._features(frame, box[None].astype(np.float32)).take(0)
        if at is not None:
            cx, cy, w, h = xyxy_to_cxcywh(check_box(at, frame.shape, 1.0)[None])[0]
        v = np.zeros(5)
        v[pf.X], v[pf.Y] = velocity
        self._init_particles(np.array([cx, cy, w, h]), velocity=v)
        self.estimate = self.s1[0].copy()
        self.confidence = 1.0
        self.lost = False

    # -- helpers -------------------------------------------------------------------------
    def _features(self, frame: np.ndarray, boxes: np.ndarray) -> ChannelFeatures:
        features = compute_features_fast if self.cfg.fast else compute_features
        return features(frame, boxes, self.channels, self.cfg.features, self.patch)

    def texture_similarity(self, frame: np.ndarray, box: np.ndarray) -> float | None:
        """Bhattacharyya coefficient (0..1) of the template's LBP histograms and those of ``box``
        in ``frame``; None without the LBP channel."""
        if self.template.lbp is None:
            return None
        f = self._features(frame, np.asarray(box, np.float32)[None])
        return float(bhattacharyya(f.lbp, self.template.lbp)[0])   # both histograms sum to 1

    def _init_particles(self, cxcywh: np.ndarray, velocity: np.ndarray) -> None:
        c = self.cfg
        h = float(cxcywh[3])
        sigma = np.array([c.init_sigma_pos * h, c.init_sigma_pos * h, 0.0, 0.0, c.init_sigma_scale])
        self.s1 = pf.initial_particles(cxcywh, c.n_particles, sigma, self.rng)
        self.s2 = self.s1 - velocity  # s_{t-2}: carries the velocity into the AR(2) model

    def _log_likelihood(self, feats: ChannelFeatures) -> tuple[np.ndarray, np.ndarray]:
        """Sum of the channels' log-likelihoods, and the mean Bhattacharyya coefficient (for confidence)."""
        c, q = self.cfg, self.template
        logl, rhos = 0.0, []
        if feats.hue is not None:  # colour: hue and saturation histograms, compared separately
            rho = 0.5 * (bhattacharyya(feats.hue, q.hue) + bhattacharyya(feats.sat, q.sat))
            logl = logl + pf.log_likelihood_from_rho(rho, c.sigma_colour)
            rhos.append(rho)
        if feats.lbp is not None:
            rho = bhattacharyya(feats.lbp, q.lbp)
            logl = logl + pf.log_likelihood_from_rho(rho, c.sigma_texture)
            rhos.append(rho)
        if feats.hog is not None:
            rho = bhattacharyya(feats.hog, q.hog)
            logl = logl + pf.log_likelihood_from_rho(rho, c.sigma_hog)
            rhos.append(rho)
        return logl, np.mean(rhos, axis=0)

    @property
    def box(self) -> np.ndarray:
        """The current estimate as xyxy (4,) float32."""
        x, y, h, w, a = self.estimate.tolist()   # pf.particle_boxes of one state, without its array overhead
        hw, hh = w * a / 2, h * a / 2
        return np.array([x - hw, y - hh, x + hw, y + hh], np.float32)

    # -- the filter ----------------------------------------------------------------------
    def update(self, frame: np.ndarray) -> tuple[np.ndarray, float]:
        """Track into ``frame``: returns (box xyxy, confidence in [0, 1])."""
        frame = _as_bgr(frame)
        if frame.shape != self.frame_shape:
            raise TlrError(f"frame size changed from {self.frame_shape[1]}x{self.frame_shape[0]} "
                           f"to {frame.shape[1]}x{frame.shape[0]}")
        if self._compiled:
            return self._update_compiled(frame)
        c = self.cfg
        size = float(self.estimate[pf.H] * self.estimate[pf.A])
        # 1. propagate: s_t = A1 s_{t-1} + A2 s_{t-2} + B N(0, Sigma)
        sigma = np.array([c.motion_sigma_pos * size, c.motion_sigma_pos * size, 0.0, 0.0, c.motion_sigma_scale])
        s = pf.transition(self.s1, self.s2, c.a1, c.a2, c.b, sigma, self.rng)
        boxes = pf.particle_boxes(s)
        # 2. weigh: w ~ c * h * R (colour, texture, distance), in log space
        logl, rho = self._log_likelihood(self._features(frame, boxes))
        logw = logl + pf.log_distance_weight(s, self.estimate[:2], c.sigma_distance * size)
        if c.sigma_scale > 0:  # (ours) the distance weight's analogue for scale: sizes change smoothly
            logw = logw + pf.log_scale_weight(s, float(self.estimate[pf.A]), c.sigma_scale)
        H, W = frame.shape[:2]
        outside = (s[:, pf.X] < 0) | (s[:, pf.X] >= W) | (s[:, pf.Y] < 0) | (s[:, pf.Y] >= H)
        logw = np.where(outside, -np.inf, logw)
        w, ok = pf.normalise_log_weights(logw)
        # 3. estimate: the weighted mean of the particles
        self.estimate = pf.weighted_mean(s, w)
        self.confidence = float(w @ rho) if ok else 0.0
        self.lost = not ok
        # 4. resample by sorted weights, weights back to 1/N, Gaussian noise for diversity
        idx = pf.sorted_resample(w, self.rng)
        noise = np.array([c.resample_sigma_pos * size, c.resample_sigma_pos * size, 0.0, 0.0, c.resample_sigma_scale])
        self.s2 = self.s1[idx]
        self.s1 = s[idx] + self.rng.standard_normal(s.shape) * noise
        self.s1[:, pf.A] = np.maximum(self.s1[:, pf.A], 0.2)
        return self.box, self.confidence

    def _update_compiled(self, frame: np.ndarray) -> tuple[np.ndarray, float]:
        """``update`` in one compiled call (``features_fast.icft_step_kernel``), with the same random
        draws in the same order."""
        q = self.template
        z_motion = self.rng.standard_normal(self.s1.shape)
        u = self.rng.random()
        z_resample = self.rng.standard_normal(self.s1.shape)
        if self._q_sqrt is None:
            empty = np.zeros(0)
            self._q_sqrt = tuple(empty if a is None else np.sqrt(a) for a in (q.hue, q.sat, q.lbp))
        self.s1, self.s2, self.estimate, conf, ok = icft_step(
            frame, self.s1, self.s2, self.estimate, z_motion, u, z_resample, self._q_sqrt, self._params, self.patch,
            self.cfg.features, "hsv" in self.channels, "lbp" in self.channels)
        self.confidence, self.lost = float(conf), not ok
        return self.box, self.confidence

    def correct(self, frame: np.ndarray, box: np.ndarray, at: np.ndarray | None = None, *,
                update_template: bool = True) -> None:
        """Re-centre on a detection: particles around ``box`` keeping the current velocity, and the
        template blended towards the detection's features (a light changes colour; with
        ``update_template=False`` the template stays, which saves computing the box's features).

        ``at`` (xyxy), when given, is where the particles go instead of ``box``: for a detection
        computed on an earlier ``frame``, the features come from the pixels the detector saw and
        the particles from the box moved by the target's motion since."""
        frame = _as_bgr(frame)
        box = check_box(box, frame.shape, 1.0)
        velocity = (self.s1 - self.s2).mean(0)
        velocity[[pf.H, pf.W, pf.A]] = 0.0
        cx, cy, w, h = xyxy_to_cxcywh((box if at is None else check_box(at, frame.shape, 1.0))[None])[0]
        if update_template:
            new = self._features(frame, box[None].astype(np.float32)).take(0)
            r = self.cfg.template_rate
            for name in ("hue", "sat", "lbp", "hog"):
                old, fresh = getattr(self.template, name), getattr(new, name)
                if old is not None:
                    setattr(self.template, name, (1 - r) * old + r * fresh)
            self._q_sqrt = None
        self._init_particles(np.array([cx, cy, w, h]), velocity)
        self.estimate = np.array([cx, cy, h, w, 1.0])
        self.lost = False


def warm_up(config: ICFTConfig) -> None:
    """Compile (or load from numba's cache) the filter's kernels now, on a tiny frame: a fresh
    machine spends seconds compiling them, which must not happen inside a thread that has a
    timeout (the pipeline calls this before its threads start)."""
    frame = np.full((48, 48, 3), 90, np.uint8)
    frame[12:36, 20:28] = (40, 40, 200)
    ICFT(frame, np.array([18.0, 10.0, 30.0, 38.0]), config=config, rng=np.random.default_rng(0)).update(frame)

