"""Run-time detection without torch: an exported ONNX model on OpenVINO (bf16 where the CPU
supports it) or ONNX Runtime, chosen automatically with an override; explicit thread count;
any input frame size; shared numpy decode and NMS; boxes in original-frame pixels."""

from __future__ import annotations

import logging
from pathlib import Path

import cv2
import numpy as np

from tlr.boxes import area as box_area, nms, overlap_of_smaller, suppress_inside
from tlr.classifier.verifier import (
    DEFAULT_VERIFIER,
    LightVerifier,
    candidate_threshold,
    fuse,
)
from tlr.detector.postprocess import (
    Letterbox,
    Window,
    candidates,
    postprocess,
    select,
    to_input_tensor,
)
from tlr.errors import TlrError
from tlr.io.models import read_tlr_onnx
from tlr.types import Detections

log = logging.getLogger(__name__)
FORMAT = "tlr-detector-1"
DEFAULT_MODEL = Path(__file__).resolve().parent.parent / "models" / "detector.onnx"
BACKENDS = ("auto", "openvino", "openvino-fp32", "onnxruntime")


class DetectorRuntime:
    """``DetectorRuntime(model_path)(frame_bgr) -> Detections`` in frame pixels.

    Args:
        model: path of an ONNX file written by ``tlr export`` (default: the shipped model).
        backend: ``auto`` (OpenVINO if importable, else ONNX Runtime), ``openvino`` (bf16 where
            the CPU has it), ``openvino-fp32``, or ``onnxruntime``.
        threads: inference threads (explicit, so the runtime cannot starve the tracker).
        score_threshold, nms_iou, max_detections: post-processing; default from the model's config.
        pyramid: further scales of the whole frame, relative to the full-frame scale (e.g.
            ``(0.375,)``; default: the model's ``detect.pyramid``): each runs on a correspondingly smaller input and contributes only boxes
            at least ``pyramid_min_height`` network pixels tall there, i.e. the lights too large for
            the full-frame pass (an image pyramid with a size range per level, as in SNIP: a
            network sees each object at the scales it was trained on). Merged by one NMS.
        verifier: a second look at each detection (``tlr.classifier.verifier``): ``"auto"`` (the
            shipped verifier with the shipped detector, none with any other model: it was trained
            on the shipped detector's false positives), ``"none"``, or a verifier ONNX file. With
            one, ``score`` is the fused score and ``score_threshold`` applies to it (default: the
            verifier's operating point); ``data`` keeps ``detector_score`` and ``light_prob``.
        one_box: returned boxes that share at least this much of the smaller one are one light's:
            one box stays, with the highest score and the extent of the largest of them at the
            operating point (``tlr.boxes.suppress_inside``; the NMS's IoU lets a box on a big
            head's lamps inside its box on the whole head through); above 1: off.
    """

    def __init__(self, model: str | Path | None = None, *, backend: str = "auto", threads: int = 1,
                 score_threshold: float | None = None, nms_iou: float | None = None, max_detections: int | None = None,
                 pyramid: tuple[float, ...] | None = None, pyramid_min_height: float | None = None,
                 verifier: str | Path | None = "auto", one_box: float = 0.5):
        path = Path(model) if model else DEFAULT_MODEL
        if not path.is_file():
            raise TlrError(f"model file not found: {path}")
        if backend not in BACKENDS:
            raise TlrError(f"backend must be one of {', '.join(BACKENDS)}, got {backend!r}")
        if threads < 1:
            raise TlrError(f"threads must be >= 1, got {threads}")
        if not one_box > 0:
            raise TlrError(f"one_box must be > 0, got {one_box}")
        self.one_box = float(one_box)
        meta, ort_sess = read_tlr_onnx(path, FORMAT, "a tlr detector", "tlr export")
        self.path, self.meta = path, meta
        dims = ort_sess.get_inputs()[0].shape
        # windows around tracked lights need a model exported with dynamic axes (tlr export does)
        self.roi_capable = not all(isinstance(d, int) for d in dims)
        self._roi = {}     # window size -> (infer request, outputs) of its windows model, compiled on first use
        self._zoom_req = {}   # the same for the zoom's windows (the detection thread's; _roi is the tracking thread's)
        self.input_width, self.input_height = meta["tlr_input_size"]
        self.strides = tuple(meta["tlr_strides"])
        self.class_names = meta["tlr_class_names"]
        detect = meta["tlr_config"].get("detect", {})
        self.verifier = _open_verifier(verifier, path, backend)
        self._roi_verifier = None   # the tracking thread's own copy of the verifier (detect_rois with verify)
        #: the model's own operating point: windows around tracked lights (``detect_rois``) use it,
        #: as they are not verified
        self.detector_threshold = detect.get("score_threshold", 0.35)
        default_thr = self.verifier.operating_point if self.verifier else self.detector_threshold
        self.score_threshold = default_thr if score_threshold is None else score_threshold
        self.nms_iou = detect.get("nms_iou", 0.45) if nms_iou is None else nms_iou
        self.max_detections = detect.get("max_detections", 100) if max_detections is None else max_detections
        self.backend = self._open(path, backend, threads, ort_sess)
        pyramid = detect.get("pyramid", ()) if pyramid is None else pyramid
        self.pyramid = tuple(float(p) for p in pyramid)
        self.pyramid_min_height = float(detect.get("pyramid_min_height", 64.0) if pyramid_min_height is None
                                        else pyramid_min_height)
        if any(not 0.1 <= p < 1.0 for p in self.pyramid):
            raise TlrError(f"pyramid scales must be in [0.1, 1), got {list(self.pyramid)}")
        if self.pyramid and self.roi_capable is False:
            raise TlrError(f"{path}: fixed input size; a pyramid needs a model exported with dynamic axes")
        self._levels = {}   # pyramid scale -> (input width, height, infer function)
        for scale in self.pyramid:   # compiled now: a first-use compile would stall a live run's detector
            self._level(scale)
        if self.verifier is not None and self.verifier.zoom.enabled and self.roi_capable:   # the second look's
            self._window_model(self.verifier.zoom.size, self._zoom_req)                  # windows, likewise

    def _open(self, path: Path, backend: str, threads: int, ort_sess) -> str:
        if backend in ("auto", "openvino", "openvino-fp32"):
            try:
                import openvino as ov
            except ImportError:
                if backend != "auto":
                    raise TlrError("backend openvino needs the openvino package: pip install openvino") from None
            else:
                core = ov.Core()
                caps = core.get_property("CPU", "OPTIMIZATION_CAPABILITIES")
                bf16 = backend != "openvino-fp32" and "BF16" in caps
                cfg = {"INFERENCE_NUM_THREADS": threads, "INFERENCE_PRECISION_HINT": "bf16" if bf16 else "f32",
                       "PERFORMANCE_HINT": "LATENCY"}
                self._ov = (core, cfg)
                compiled = self._compile_openvino(path, [1, 3, self.input_height, self.input_width])
                self._uint8_input = True
                self._request = compiled.create_infer_request()
                self._outputs = compiled.outputs
                self._run = self._run_openvino
                return "openvino-bf16" if bf16 else "openvino-fp32"
        import onnxruntime as ort

        opts = ort.SessionOptions()
        opts.intra_op_num_threads = threads
        opts.inter_op_num_threads = 1
        self._sess = ort.InferenceSession(str(path), opts, providers=["CPUExecutionProvider"])
        self._run = self._run_ort
        self._ov = None
        self._uint8_input = False
        return "onnxruntime"

    def _compile_openvino(self, path: Path, shape: list[int]):
        """Compile for a fixed input shape (batch -1: any), with uint8 BGR NHWC in: conversion,
        BGR->RGB, /255 and NCHW happen inside the compiled graph."""
        import openvino as ov
        from openvino.preprocess import ColorFormat, PrePostProcessor

        core, cfg = self._ov
        model = core.read_model(str(path))
        if model.inputs[0].get_partial_shape().is_dynamic:
            model.reshape({0: shape})
        ppp = PrePostProcessor(model)
        ppp.input().tensor().set_element_type(ov.Type.u8).set_layout(ov.Layout("NHWC")) \
            .set_color_format(ColorFormat.BGR)
        ppp.input().model().set_layout(ov.Layout("NCHW"))
        ppp.input().preprocess().convert_element_type(ov.Type.f32).convert_color(ColorFormat.RGB).scale(255.0)
        return core.compile_model(ppp.build(), "CPU", cfg)

    def _run_openvino(self, x: np.ndarray) -> list[np.ndarray]:
        res = self._request.infer({0: x})
        return [res[o][0] for o in self._outputs]

    def _run_ort(self, x: np.ndarray) -> list[np.ndarray]:
        return [o[0] for o in self._sess.run(None, {"image": x})]

    def raw(self, frame: np.ndarray) -> tuple[list[np.ndarray], Letterbox]:
        if frame.ndim == 2:
            frame = np.repeat(frame[..., None], 3, axis=2)
        if frame.ndim != 3 or frame.shape[2] != 3 or frame.dtype != np.uint8:
            raise TlrError(f"frames must be BGR uint8 (H, W, 3), got {frame.dtype} {frame.shape}")
        lb = Letterbox.fit(frame.shape[1], frame.shape[0], self.input_width, self.input_height)
        canvas = lb.apply(frame, self.input_width, self.input_height)
        x = np.ascontiguousarray(canvas)[None] if self._uint8_input else to_input_tensor(canvas)
        return self._run(x), lb

    def __call__(self, frame: np.ndarray, score_threshold: float | None = None) -> Detections:
        dets = self._detect(frame, self.score_threshold if score_threshold is None else score_threshold)
        if self.one_box <= 1 and len(dets) > 1:
            dets = self._one_box_a_light(dets)
        return dets

    def _one_box_a_light(self, dets: Detections) -> Detections:
        """Of boxes sharing ``one_box`` of the smaller one, the highest-scored stays (its score and
        class), with the extent of the largest of them that reaches the operating point: on a big
        head the higher-scored is often the box on its lamps, inside the one on the whole head.
        Only boxes at the operating point lend their extent, so the result at a lower threshold,
        thresholded, is the result at the operating point."""
        groups = suppress_inside(dets.xyxy, dets.score, self.one_box)
        keep = np.array(sorted(groups), np.int64)
        out = dets[keep]
        area = box_area(dets.xyxy)
        for k, j in enumerate(keep):
            lenders = [i for i in groups[int(j)] if dets.score[i] >= self.score_threshold and area[i] > area[j]]
            if lenders:
                out.xyxy[k] = dets.xyxy[max(lenders, key=lambda i: area[i])]
        return out

    def _detect(self, frame: np.ndarray, thr: float) -> Detections:
        if self.verifier is None:
            return self.detect_only(frame, thr)
        fusion, zoom = self.verifier.fusion, self.verifier.zoom
        zooming = zoom.enabled
        cand_thr = candidate_threshold(thr, fusion)
        dets = self.detect_only(frame, min(cand_thr, zoom.min_score) if zooming else cand_thr)
        if not len(dets):
            return dets
        # box sizes at the detector's input scale: the fusion's weight follows what the detector saw
        to_input = Letterbox.fit(frame.shape[1], frame.shape[0], self.input_width, self.input_height).scale
        size = np.maximum(dets.xyxy[:, 2] - dets.xyxy[:, 0], dets.xyxy[:, 3] - dets.xyxy[:, 1]) * to_input
        looked = self._zoom(frame, dets, size, zoom, to_input) if zooming else None
        keep = dets.score >= candidate_threshold(thr, fusion, size)   # the boxes whose fused score can reach thr
        dets, size = dets[np.nonzero(keep)[0]], size[keep]
        if looked is not None and len(looked):
            dets = Detections.concatenate([dets, looked[0]])
            size = np.concatenate([size, looked[1]])
        if not len(dets):
            return dets
        dets = _fused(dets, self.verifier(frame, dets.xyxy), size, fusion, thr)
        if looked is not None and len(dets):   # a head seen in the frame and in its window: one box
            dets = dets[nms(dets.xyxy, dets.score, self.nms_iou)]
        order = np.argsort(-dets.score, kind="stable")
        return dets[order]

    def _zoom(self, frame: np.ndarray, dets: Detections, size: np.ndarray, zoom, to_input: float):
        """The second look at big candidates (``tlr.classifier.config.Zoom``): the detector's boxes
        in a window around each of the ``zoom.max_windows`` highest-scored candidates at least
        ``zoom.min_px`` long at its input, and their sizes at the window's input; or None."""
        big = np.nonzero((size >= zoom.min_px) & (dets.score >= zoom.min_score))[0]
        if not len(big):
            return None
        big = big[np.argsort(-dets.score[big], kind="stable")[:zoom.max_windows]]
        found = self._windows(frame, dets.xyxy[big], zoom.size, zoom.context, zoom.min_score, 1.0, 0, self._zoom_req)
        # a window refines its candidate (the housing around a lit lamp's box, a box placed better):
        # only its boxes that share at least half of the smaller of the two with the candidate count,
        # not whatever else the window shows
        found = [d[np.nonzero(overlap_of_smaller(d.xyxy, dets.xyxy[k:k + 1])[:, 0] >= 0.5)[0]] for d, k in zip(found, big)]
        found = [d for d in found if len(d)]
        if not found:
            return None
        looked = Detections.concatenate(found)
        # each window shows its head at about zoom.size / zoom.context input pixels, not at its frame size
        side = np.maximum(looked.xyxy[:, 2] - looked.xyxy[:, 0], looked.xyxy[:, 3] - looked.xyxy[:, 1])
        return looked, np.minimum(side * to_input, float(zoom.size) / zoom.context)

    def detect_only(self, frame: np.ndarray, thr: float) -> Detections:
        """The detector's own boxes at score ``thr`` (no verifier)."""
        outs, lb = self.raw(frame)
        if not self.pyramid:
            return postprocess(outs, self.strides, lb, score_threshold=thr, nms_iou=self.nms_iou,
                               max_detections=self.max_detections)
        found = [candidates(outs, self.strides, lb, score_threshold=thr)]
        if frame.ndim == 2:
            frame = np.repeat(frame[..., None], 3, axis=2)
        for scale in self.pyramid:
            w, h, infer = self._level(scale)
            level = Letterbox.fit(frame.shape[1], frame.shape[0], w, h)
            found.append(candidates(infer(level.apply(frame, w, h)), self.strides, level, score_threshold=thr,
                                    min_height=self.pyramid_min_height))
        boxes, scores, probs = (np.concatenate(parts) for parts in zip(*found))
        return select(boxes, scores, probs, nms_iou=self.nms_iou, max_detections=self.max_detections,
                      num_classes=len(self.class_names))

    def _level(self, scale: float):
        """(input width, height, canvas -> raw outputs) of a pyramid level: the network input
        scaled by ``scale``, rounded to the largest stride; its own compiled model."""
        if scale not in self._levels:
            s = max(self.strides)
            w = max(s, int(round(self.input_width * scale / s)) * s)
            h = max(s, int(round(self.input_height * scale / s)) * s)
            if self._ov is not None:
                compiled = self._compile_openvino(self.path, [1, 3, h, w])
                request, outputs = compiled.create_infer_request(), compiled.outputs

                def infer(canvas, request=request, outputs=outputs):
                    res = request.infer({0: np.ascontiguousarray(canvas)[None]})
                    return [res[o][0] for o in outputs]
            else:
                def infer(canvas):
                    return [o[0] for o in self._sess.run(None, {"image": to_input_tensor(canvas)})]
            self._levels[scale] = (w, h, infer)
        return self._levels[scale]

    def detect_rois(self, frame: np.ndarray, boxes: np.ndarray, *, size: int = 96, context: float = 3.0,
                    score_threshold: float | None = None, zoom: float = 1.0, small_size: int = 0,
                    verify: bool = False) -> list[Detections]:
        """Detect inside a square window around each of ``boxes`` (xyxy, frame pixels): one batch
        of ``size`` x ``size`` network inputs. A window is ``context`` times the box's long side,
        and never smaller than ``size`` network pixels at ``zoom`` times the full frame's scale
        (but never finer than the frame's own pixels where the full frame is shrunk), so a small
        light is seen at least as sharply as in a full-frame detection. ``small_size`` (a
        multiple of 32, 0: off): a light whose ``context`` fits in that many network pixels at the
        same scale gets a window of that size instead (as sharp, less around it; a second batch).
        ``verify`` (with a verifier): the windows' boxes get the verifier's second look too, fused
        by their size at the window's input, and ``score_threshold`` (default: the verifier's
        operating point) applies to the fused score, as in a full-frame detection; without it the
        detector's own score at its own threshold decides. Returns one ``Detections`` per box, in
        frame pixels. Thread-safe against ``__call__`` (its own compiled models and requests, and
        its own verifier)."""
        if not self.roi_capable:
            raise TlrError(f"{self.path}: fixed input size; windows around tracks need a model exported "
                           "with dynamic axes (re-export it with 'tlr export')")
        if size % 32 or small_size % 32 or small_size < 0:
            raise TlrError(f"window sizes must be a multiple of 32, got {size} and {small_size}")
        if verify and self.verifier is not None:
            return self._verified_windows(frame, boxes, size, context, self.score_threshold if score_threshold is None
                                          else score_threshold, zoom, small_size)
        thr = ((self.detector_threshold if self.verifier else self.score_threshold) if score_threshold is None
               else score_threshold)
        return self._windows(frame, boxes, size, context, thr, zoom, small_size, self._roi)

    def _verified_windows(self, frame: np.ndarray, boxes: np.ndarray, size: int, context: float, thr: float,
                          zoom: float, small_size: int) -> list[Detections]:
        """``detect_rois`` with ``verify``: every box whose fused score can reach ``thr`` at its
        size in its window, verified (one batch over all windows) and kept at fused ``thr``."""
        fusion = self.verifier.fusion
        scales: list[float] = []
        found = self._windows(frame, boxes, size, context, candidate_threshold(thr, fusion), zoom, small_size,
                              self._roi, scales)
        sizes = []
        for k, (d, scale) in enumerate(zip(found, scales)):
            side = np.maximum(d.xyxy[:, 2] - d.xyxy[:, 0], d.xyxy[:, 3] - d.xyxy[:, 1]) * scale
            keep = np.nonzero(d.score >= candidate_threshold(thr, fusion, side))[0]
            found[k] = d[keep]
            sizes.append(side[keep])
        counts = [len(d) for d in found]
        if not sum(counts):
            return found
        if self._roi_verifier is None:   # the tracking thread's own (a compiled request is not thread-safe)
            self._roi_verifier = LightVerifier(self.verifier.path, backend=self.verifier.backend)
        prob = np.split(self._roi_verifier(frame, Detections.concatenate([d for d in found if len(d)]).xyxy),
                        np.cumsum(counts)[:-1])
        out = []
        for d, p, side in zip(found, prob, sizes):
            if len(d):
                d = _fused(d, p, side, fusion, thr)
                d = d[np.argsort(-d.score, kind="stable")]
            out.append(d)
        return out

    def _windows(self, frame: np.ndarray, boxes: np.ndarray, size: int, context: float, thr: float, zoom: float,
                 small_size: int, requests: dict, scales: list | None = None) -> list[Detections]:
        """``detect_rois``'s work, with the compiled requests of ``requests`` (the tracking
        thread's windows and the detection thread's zoom each have their own); ``scales``, when
        given, gets each window's network pixels per frame pixel."""
        boxes = np.asarray(boxes, np.float32).reshape(-1, 4)
        if len(boxes) == 0:
            return []
        if frame.ndim == 2:
            frame = np.repeat(frame[..., None], 3, axis=2)
        H, W = frame.shape[:2]
        if zoom < 1.0:
            raise TlrError(f"window zoom must be >= 1, got {zoom}")
        full = Letterbox.fit(W, H, self.input_width, self.input_height).scale
        finest = min(full * zoom, max(full, 1.0))   # network pixels per frame pixel, at most
        windows, groups = [], {}
        for k, (x1, y1, x2, y2) in enumerate(boxes):
            need = context * max(x2 - x1, y2 - y1)
            net = small_size if 0 < small_size < size and need <= small_size / finest else size
            side = max(net / finest, need)
            win = Window((x1 + x2 - side) / 2, (y1 + y2 - side) / 2, net / side, W, H)
            windows.append(win)
            if scales is not None:
                scales.append(win.scale)
            groups.setdefault(net, []).append((k, win.apply(frame, net)))
        found: list[Detections | None] = [None] * len(boxes)
        for net, items in groups.items():
            outs = self._infer_windows(np.stack([c for _, c in items]), net, requests)
            for i, (k, _) in enumerate(items):
                found[k] = postprocess([o[i] for o in outs], self.strides, windows[k], score_threshold=thr,
                                       nms_iou=self.nms_iou, max_detections=self.max_detections)
        return found

    def _window_model(self, size: int, requests: dict) -> None:
        """Compile the ``size`` x ``size`` windows model into ``requests`` (OpenVINO; ONNX Runtime
        needs none)."""
        if self._ov is not None and size not in requests:
            compiled = self._compile_openvino(self.path, [-1, 3, size, size])
            requests[size] = (compiled.create_infer_request(), compiled.outputs)

    def _infer_windows(self, batch: np.ndarray, size: int, requests: dict) -> list[np.ndarray]:
        if self._ov is not None:
            self._window_model(size, requests)
            request, outputs = requests[size]
            res = request.infer({0: batch})
            return [res[o] for o in outputs]
        return self._sess.run(None, {"image": cv2.dnn.blobFromImages(list(batch), 1.0 / 255.0, swapRB=True)})


def _fused(dets: Detections, prob: np.ndarray, size: np.ndarray, fusion, thr: float) -> Detections:
    """``dets`` scored by the fusion of their detector score and the verifier's ``prob`` (boxes
    of longer side ``size`` at the detector's input), both kept in ``data``; those at ``thr``."""
    fused = fuse(dets.score, prob, size, fusion)
    dets.data["detector_score"], dets.data["light_prob"] = dets.score, prob
    dets.score = fused
    return dets[np.nonzero(fused >= thr)[0]]


def _open_verifier(verifier, model_path: Path, backend: str):
    """The ``LightVerifier`` that ``verifier`` names for the detector at ``model_path``, or None."""
    if verifier is None or verifier == "none":
        return None
    if verifier == "auto":
        if model_path.resolve() != DEFAULT_MODEL.resolve() or not DEFAULT_VERIFIER.is_file():
            return None
        verifier = DEFAULT_VERIFIER
    return LightVerifier(verifier, backend=backend)
