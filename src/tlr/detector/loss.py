"""Target assignment and loss for the anchor-free head.

Assignment (per ground-truth light): one output stride, the one whose typical size ``4 * s`` is
closest to the box's long side in log scale; positives are the cells of that stride whose centre
lies within ``radius * s`` of the box centre along both axes (2-4 cells, so even a 3 px light at
stride 8 gets positives). Cells of that stride inside the box but not positive, and cells of
any stride inside a don't-care box, are ignored by the objectness loss.

Loss = obj_weight * focal(objectness) / n_pos + box_weight * mean GIoU loss + cls_weight * mean CE.
"""

from __future__ import annotations

import math

import torch
from torch.nn import functional as F

from tlr.detector.config import LossConfig
from tlr.detector.postprocess import MAX_LOG_SIZE


def assign_level(long_side: torch.Tensor, strides: tuple[int, ...]) -> torch.Tensor:
    s = torch.tensor(strides, dtype=torch.float32, device=long_side.device)
    cost = (torch.log2(long_side.clamp(min=1.0))[:, None] - torch.log2(4 * s)[None, :]).abs()
    return cost.argmin(1)


def giou(a: torch.Tensor, b: torch.Tensor) -> torch.Tensor:
    lt, rb = torch.max(a[:, :2], b[:, :2]), torch.min(a[:, 2:], b[:, 2:])
    inter = (rb - lt).clamp(min=0).prod(1)
    area_a = (a[:, 2:] - a[:, :2]).clamp(min=0).prod(1)
    area_b = (b[:, 2:] - b[:, :2]).clamp(min=0).prod(1)
    union = area_a + area_b - inter + 1e-7
    iou = inter / union
    elt, erb = torch.min(a[:, :2], b[:, :2]), torch.max(a[:, 2:], b[:, 2:])
    enclose = (erb - elt).clamp(min=0).prod(1) + 1e-7
    return iou - (enclose - union) / enclose


def build_targets(targets: list[torch.Tensor], shapes: list[tuple[int, int]], strides: tuple[int, ...], radius: float):
    """Per stride: obj target (B, H, W), ignore mask (B, H, W), and the positives' (b, gy, gx,
    box xyxy, class) lists."""
    B = len(targets)
    obj = [torch.zeros(B, h, w) for h, w in shapes]
    ignore = [torch.zeros(B, h, w, dtype=torch.bool) for h, w in shapes]
    owner_area = [torch.full((B, h, w), float("inf")) for h, w in shapes]
    pos = [dict(b=[], gy=[], gx=[], box=[], cls=[]) for _ in strides]
    for b, t in enumerate(targets):
        if len(t) == 0:
            continue
        cls, boxes = t[:, 0].long(), t[:, 1:]
        wh = boxes[:, 2:] - boxes[:, :2]
        centre = (boxes[:, :2] + boxes[:, 2:]) / 2
        for j in torch.nonzero(cls < 0).flatten().tolist():  # don't-care boxes: ignore everywhere
            for k, s in enumerate(strides):
                h, w = shapes[k]
                x1, y1, x2, y2 = (boxes[j] / s).tolist()
                gx1, gx2 = max(0, math.floor(x1 - 0.5)), min(w, math.ceil(x2 - 0.5) + 1)
                gy1, gy2 = max(0, math.floor(y1 - 0.5)), min(h, math.ceil(y2 - 0.5) + 1)
                if gx2 > gx1 and gy2 > gy1:
                    ignore[k][b, gy1:gy2, gx1:gx2] = True
        real = torch.nonzero(cls >= 0).flatten()
        if len(real) == 0:
            continue
        levels = assign_level(wh[real].max(1).values, strides)
        for j, k in zip(real.tolist(), levels.tolist()):
            s = strides[k]
            h, w = shapes[k]
            x1, y1, x2, y2 = (boxes[j] / s).tolist()
            gx1, gx2 = max(0, math.floor(x1 - 0.5)), min(w, math.ceil(x2 - 0.5) + 1)
            gy1, gy2 = max(0, math.floor(y1 - 0.5)), min(h, math.ceil(y2 - 0.5) + 1)
            if gx2 > gx1 and gy2 > gy1:
                ignore[k][b, gy1:gy2, gx1:gx2] = True  # inside the box: not a negative
            cx, cy = (centre[j] / s).tolist()
            area = float(wh[j].prod())
            for gy in range(math.floor(cy - 0.5 - radius), math.floor(cy - 0.5 + radius) + 2):
                for gx in range(math.floor(cx - 0.5 - radius), math.floor(cx - 0.5 + radius) + 2):
                    if not (0 <= gx < w and 0 <= gy < h):
                        continue
                    if abs(gx + 0.5 - cx) > radius or abs(gy + 0.5 - cy) > radius:
                        continue
                    if area >= owner_area[k][b, gy, gx]:
                        continue  # a smaller light already owns this cell
                    owner_area[k][b, gy, gx] = area
                    obj[k][b, gy, gx] = 1.0
                    P = pos[k]
                    P["b"].append(b); P["gy"].append(gy); P["gx"].append(gx)
                    P["box"].append(boxes[j]); P["cls"].append(int(cls[j]))
    for k in range(len(strides)):  # a cell owned twice keeps its last (smallest) owner only
        P = pos[k]
        if P["b"]:
            key = {}
            for i, (b, gy, gx) in enumerate(zip(P["b"], P["gy"], P["gx"])):
                key[(b, gy, gx)] = i
            idx = sorted(key.values())
            for name in P:
                P[name] = [P[name][i] for i in idx]
        ignore[k] &= obj[k] == 0
    return obj, ignore, pos


def detector_loss(outputs: list[torch.Tensor], targets: list[torch.Tensor], strides: tuple[int, ...],
                  cfg: LossConfig) -> tuple[torch.Tensor, dict[str, float]]:
    """``outputs``: per stride ``(B, H, W, 5 + C)`` raw; ``targets``: per image ``(M, 5)``
    ``[class or -1, x1, y1, x2, y2]`` in input pixels."""
    shapes = [tuple(o.shape[1:3]) for o in outputs]
    obj_t, ignore, pos = build_targets(targets, shapes, strides, cfg.radius)
    dev = outputs[0].device
    obj_loss = torch.zeros((), device=dev)
    pred_boxes, gt_boxes, pred_cls, gt_cls = [], [], [], []
    n_pos = 0
    for k, (out, s) in enumerate(zip(outputs, strides)):
        out = out.float()
        t = obj_t[k].to(dev)
        keep = ~ignore[k].to(dev)
        logit = out[..., 0]
        # sigmoid focal loss (Lin et al. 2017) over cells that are neither ignored nor ambiguous
        p = torch.sigmoid(logit)
        ce = F.binary_cross_entropy_with_logits(logit, t, reduction="none")
        p_t = p * t + (1 - p) * (1 - t)
        a_t = cfg.focal_alpha * t + (1 - cfg.focal_alpha) * (1 - t)
        obj_loss = obj_loss + (a_t * (1 - p_t) ** cfg.focal_gamma * ce)[keep].sum()
        P = pos[k]
        if not P["b"]:
            continue
        b = torch.tensor(P["b"], device=dev); gy = torch.tensor(P["gy"], device=dev); gx = torch.tensor(P["gx"], device=dev)
        q = out[b, gy, gx]
        cx = (gx + 0.5 + q[:, 1]) * s
        cy = (gy + 0.5 + q[:, 2]) * s
        w = torch.exp(q[:, 3].clamp(max=MAX_LOG_SIZE)) * s
        h = torch.exp(q[:, 4].clamp(max=MAX_LOG_SIZE)) * s
        pred_boxes.append(torch.stack([cx - w / 2, cy - h / 2, cx + w / 2, cy + h / 2], 1))
        gt_boxes.append(torch.stack(P["box"]).to(dev))
        pred_cls.append(q[:, 5:])
        gt_cls.append(torch.tensor(P["cls"], device=dev))
        n_pos += len(P["b"])
    obj_loss = obj_loss / max(1, n_pos)
    if n_pos:
        pb, gb = torch.cat(pred_boxes), torch.cat(gt_boxes)
        box_loss = (1 - giou(pb, gb)).mean()
        cls_loss = F.cross_entropy(torch.cat(pred_cls), torch.cat(gt_cls))
    else:
        box_loss = cls_loss = torch.zeros((), device=dev)
    total = cfg.obj_weight * obj_loss + cfg.box_weight * box_loss + cfg.cls_weight * cls_loss
    return total, {"obj": obj_loss.item(), "box": box_loss.item(), "cls": cls_loss.item(), "pos": n_pos}
