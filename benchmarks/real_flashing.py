"""A real light made to flash, and covered for a second, on real footage, through `tlr run`.

No real video here has a flashing light with labels, so this makes one from a real one: the
udacity_site sequence's red run (frames left0489-left0573: one real signal head on a pole,
17-33 px tall, the car driving towards it, labelled on 13 of its frames; the boxes between are
interpolated). Two clips, each written as an mp4 at 10 frames/s (about the bag's rate):

- *flashing*: after 1 s lit, the red lamp is darkened in every other half second (its bright
  pixels painted with the housing's own dark grey): a flashing red, 1 s period;
- *covered*: a grey board (the colour of the lot's tarmac) hides the whole head for 1 s in the
  middle of the run.

Each clip goes through ``tlr run`` as a user would run it (every-frame mode, the shipped
detector and classifier), and its ``lights.jsonl`` is scored against the head's box: the ids
reported on it, the share of its frames after its first 2 s reported flashing (flashing clip),
its state in the dark phases, GREEN (never right here), and whether it comes back with its old id
after the cover (covered clip). A contact sheet of annotated frames is written beside it.

    python benchmarks/real_flashing.py [--model ONNX --verifier auto|none|ONNX --name SUFFIX]

Writes benchmarks/results/real_flashing.{md,json} and real_flashing.jpg.
"""

from __future__ import annotations

import csv
import json
import subprocess
import sys
from pathlib import Path

import cv2
import numpy as np

sys.path.insert(0, str(Path(__file__).parent))
from _machine import add_candidate_args, describe, results_suffix  # noqa: E402

ROOT = Path(__file__).resolve().parents[1]
DATA = ROOT.parent / "shared" / "data" / "udacity_site"
CACHE = ROOT / "benchmarks" / ".cache" / "real_flashing"
FIRST, LAST, FPS = 489, 573, 10.0
HALF = 5   # frames in half a flashing period (0.5 s at 10 frames/s)


def head_boxes() -> dict[int, np.ndarray]:
    """Frame number -> the head's box, labelled or interpolated between the labelled frames."""
    known = {}
    with open(DATA / "labels.csv", newline="") as f:
        for r in csv.DictReader(f):
            n = int(Path(r["image"]).stem[4:])
            if r["colour"] and FIRST <= n <= LAST:
                known[n] = np.array([float(r[k]) for k in ("xmin", "ymin", "xmax", "ymax")], np.float32)
    ks = sorted(known)
    out = {}
    for n in range(FIRST, LAST + 1):
        a = max(k for k in ks if k <= n)
        b = min(k for k in ks if k >= n)
        w = 0.0 if b == a else (n - a) / (b - a)
        out[n] = (1 - w) * known[a] + w * known[b]
    return out


def darken(frame: np.ndarray, box: np.ndarray) -> None:
    """Paint the lit lamp of the head at ``box`` dark: its pixels brighter than the housing
    (well above the box's median) take the housing's dark grey, with a pixel of margin for the
    lamp's glow."""
    x1, y1 = int(np.floor(box[0])) - 1, int(np.floor(box[1])) - 1
    x2, y2 = int(np.ceil(box[2])) + 1, int(np.ceil(box[3])) + 1
    roi = frame[y1:y2, x1:x2]
    v = roi.max(axis=2).astype(np.float32)
    dark = np.percentile(roi.reshape(-1, 3), 20, axis=0)
    lit = v > np.median(v) + 25
    lit = cv2.dilate(lit.astype(np.uint8), np.ones((3, 3), np.uint8)) > 0
    roi[lit] = dark.astype(np.uint8)


def make_clip(kind: str, boxes: dict[int, np.ndarray]) -> tuple[Path, dict[int, str]]:
    """The clip's mp4 and, per frame index in it, the head's truth: lit, dark or covered."""
    path = CACHE / f"{kind}.mp4"
    truth = {}
    frames = []
    for i, n in enumerate(range(FIRST, LAST + 1)):
        img = cv2.imread(str(DATA / "frames" / f"left{n:04d}.jpg"))
        truth[i] = "lit"
        if kind == "flashing" and i >= 2 * HALF and (i // HALF) % 2 == 1:
            darken(img, boxes[n])
            truth[i] = "dark"
        if kind == "covered" and 35 <= i < 45:
            b = boxes[n]
            x1, y1, x2, y2 = int(b[0]) - 4, int(b[1]) - 4, int(np.ceil(b[2])) + 4, int(np.ceil(b[3])) + 4
            img[y1:y2, x1:x2] = np.median(img[200:, :].reshape(-1, 3), axis=0).astype(np.uint8)
            truth[i] = "covered"
        frames.append(img)
    CACHE.mkdir(parents=True, exist_ok=True)
    h, w = frames[0].shape[:2]
    writer = cv2.VideoWriter(str(path), cv2.VideoWriter_fourcc(*"mp4v"), FPS, (w, h))
    for f in frames:
        writer.write(f)
    writer.release()
    return path, truth


def run_tlr(clip: Path, model: str | None = None, verifier: str = "auto", settings: list[str] = ()) -> list[dict]:
    out = CACHE / f"{clip.stem}_out"
    extra = (["--model", model] if model else []) + (["--set", f"detector.verifier={verifier}"] if verifier != "auto" else [])
    extra += [a for s in settings for a in ("--set", s)]
    subprocess.run([sys.executable, "-m", "tlr.cli", "run", str(clip), "--out", str(out), *extra], check=True,
                   stdout=subprocess.DEVNULL)
    with open(out / "lights.jsonl", encoding="utf-8") as f:
        return [json.loads(line) for line in f]


def on_head(record: dict, box: np.ndarray) -> dict | None:
    """The reported light on the head: its centre within one head height, of a height within 2x."""
    h = float(box[3] - box[1])
    c = (box[:2] + box[2:]) / 2
    best, best_d = None, np.inf
    for light in record["lights"]:
        b = np.asarray(light["box"], np.float32)
        d = float(np.linalg.norm((b[:2] + b[2:]) / 2 - c))
        ratio = float(b[3] - b[1]) / h
        if d <= h and 0.5 <= ratio <= 2.0 and d < best_d:
            best, best_d = light, d
    return best


def score(kind: str, records: list[dict], truth: dict[int, str], boxes: dict[int, np.ndarray]) -> dict:
    ids, flashing, dark_states, green = [], [], [], 0
    heads = [on_head(r, boxes[FIRST + i]) for i, r in enumerate(records)]
    seen = [h is not None for h in heads]
    first_t = None
    for i, (rec, light) in enumerate(zip(records, heads)):
        if light is None:
            continue
        ids.append(light["id"])
        first_t = rec["timestamp"] if first_t is None else first_t
        green += int(light["state"] == "green")
        if truth[i] == "dark":
            dark_states.append("flashing " + light["state"] if light["flashing"] else light["state"])
        if kind == "flashing" and rec["timestamp"] - first_t > 2.0:
            flashing.append(light["flashing"])
    row = {"clip": kind, "frames": len(records), "frames_reported": int(sum(seen)),
           "ids": sorted(set(ids)), "green_frames": green}
    if kind == "flashing":
        row["flashing_share_after_2s"] = float(np.mean(flashing)) if flashing else 0.0
        row["dark_phase_states"] = {s: dark_states.count(s) for s in sorted(set(dark_states))}
        row["dark_frames"] = sum(v == "dark" for v in truth.values())
    else:
        before = {x["id"] for x in heads[20:35] if x is not None}
        after = {x["id"] for x in heads[50:] if x is not None}
        row["id_before_cover"], row["ids_after_cover"] = sorted(before), sorted(after)
        row["reported_while_covered"] = int(sum(seen[35:45]))
    return row


def contact_sheet(clip: Path, records: list[dict], picks: list[int], out: Path) -> None:
    """Annotated frames (the pipeline's own annotated video) at ``picks``, the head enlarged."""
    cap = cv2.VideoCapture(str(CACHE / f"{clip.stem}_out" / "annotated.mp4"))
    frames = []
    while True:
        ok, f = cap.read()
        if not ok:
            break
        frames.append(f)
    tiles = []
    for i in picks:
        if i >= len(frames):
            continue
        f = frames[i]
        f = cv2.resize(f, (f.shape[1] * 2, f.shape[0] * 2), interpolation=cv2.INTER_NEAREST)
        cv2.putText(f, f"{clip.stem} frame {i}", (6, 18), cv2.FONT_HERSHEY_SIMPLEX, 0.5, (255, 255, 255), 1)
        tiles.append(f)
    rows = [np.hstack(tiles[k:k + 4]) for k in range(0, len(tiles) - len(tiles) % 4, 4)]
    cv2.imwrite(str(out), np.vstack(rows), [cv2.IMWRITE_JPEG_QUALITY, 85])


def main() -> None:
    import argparse

    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    add_candidate_args(ap)
    args = ap.parse_args()
    if not (DATA / "labels.csv").exists():
        sys.exit(f"no {DATA}: this benchmark needs the shared udacity_site sequence")
    boxes = head_boxes()
    rows, sheets = [], []
    for kind in ("flashing", "covered"):
        clip, truth = make_clip(kind, boxes)
        records = run_tlr(clip, args.model, args.verifier, args.set)
        rows.append(score(kind, records, truth, boxes))
        print(rows[-1], flush=True)
        sheets.append((clip, records))
    res = ROOT / "benchmarks" / "results"
    suffix = results_suffix(args)
    fl, cov = rows
    lines = ["# A real light made to flash, and covered for a second (`tlr run` on real footage)", "",
             f"Machine: {describe()}", "Command: `python benchmarks/real_flashing.py " + " ".join(sys.argv[1:]) + "`", "",
             f"udacity_site frames left{FIRST:04d}-left{LAST:04d} (one real red head, 17-33 px tall, the car driving "
             f"towards it), as mp4 clips at {FPS:.0f} frames/s through `tlr run` (every-frame mode, "
             f"{'shipped models' if args.model is None else args.model + ', verifier ' + args.verifier}). "
             "Flashing: the red lamp painted dark in every other half second after the first second. Covered: a grey "
             "board over the head for 1 s (frames 35-44).", "",
             "| clip | frames | frames the head is reported | ids on the head | flashing after its first 2 s "
             "| states in the dark phases | GREEN frames |", "|---|---|---|---|---|---|---|",
             f"| flashing | {fl['frames']} | {fl['frames_reported']} | {fl['ids']} | "
             f"{100 * fl['flashing_share_after_2s']:.0f} % | {fl['dark_phase_states']} (of {fl['dark_frames']}) | "
             f"{fl['green_frames']} |",
             f"| covered | {cov['frames']} | {cov['frames_reported']} | {cov['ids']} | - | - | {cov['green_frames']} |", "",
             f"Covered clip: id before the cover {cov['id_before_cover']}, ids after it {cov['ids_after_cover']}, "
             f"reported on {cov['reported_while_covered']} of the 10 covered frames.", "",
             f"![annotated frames](real_flashing{suffix}.jpg)"]
    (res / f"real_flashing{suffix}.md").write_text("\n".join(lines) + "\n")
    (res / f"real_flashing{suffix}.json").write_text(json.dumps(rows, indent=1))
    contact_sheet(sheets[0][0], sheets[0][1], [8, 12, 16, 22, 27, 32, 37, 42], res / f"real_flashing{suffix}.jpg")
    print("\n".join(lines))


if __name__ == "__main__":
    main()
