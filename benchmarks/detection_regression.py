"""Does a change to the detector change what it detects? Record, then compare.

Usage:
  python benchmarks/detection_regression.py record OUT.json [--seeds 1-9] [--presets plain,shooting,upside_down,busy_room]
         [--cache DIR]
  python benchmarks/detection_regression.py compare BEFORE.json AFTER.json [--tol-px 1e-3]

``record`` runs what `platform detect` does (prime on the first 15 frames, then
every frame through ``LaserPipeline``) on the rendered room videos
(``sensors.synthetic_room.RoomVideo``) and stores, per video, every frame's
status, spots (x, y, score) and rejected candidates (reason, x, y), the hits
(onset index, x, y) and the score against the truth. Rendering is the slow
part: ``--cache DIR`` keeps the decoded frames as .npy (~1.9 GB per seed for
the four presets; not for the repository). To record the code of another
commit, run with that checkout first on PYTHONPATH
(``PYTHONPATH=CHECKOUT/plugins:CHECKOUT/platform``).

``compare`` reports, per video, frames whose status or spot/rejection list
differs, the largest position change of matched spots and hits, and the
scores side by side; it exits 1 on any difference beyond ``--tol-px``.
"""

from __future__ import annotations

import argparse
import collections
import json
import sys
from pathlib import Path

import numpy as np


def _frames(preset: str, seed: int, cache: Path | None):
    from sensors.synthetic_room import RoomVideo

    v = RoomVideo(preset, seed)
    if cache is None:
        return v, list(v.frames())
    path = cache / f"{preset}_{seed}.npy"
    if not path.exists():
        frames = np.stack(list(v.frames()))
        cache.mkdir(parents=True, exist_ok=True)
        np.save(path.with_suffix(".tmp.npy"), frames)
        path.with_suffix(".tmp.npy").rename(path)
    return v, np.load(path, mmap_mode="r")


def run_video(preset: str, seed: int, cache: Path | None) -> dict:
    import sensors.detection
    from sensors.frames import Frame
    from sensors.pipeline import LaserPipeline
    from sensors.pulse_scoring import score

    v, frames = _frames(preset, seed, cache)
    pipe = LaserPipeline()
    pipe.detector.prime([np.asarray(f) for f in frames[:15]])
    hits, per_frame = [], []
    for i in range(len(frames)):
        img = np.ascontiguousarray(frames[i])
        hits += pipe.process(Frame(img, i, None, int(round(i * 1e9 / v.c.fps)), v.c.exposure_s))
        d = pipe.last_detections
        per_frame.append({
            "status": d.status,
            "spots": [[s.x, s.y, s.sigma_score] for s in d],
            "rejected": [[c.reason, c.x, c.y] for c in d.rejected],
        })
    hits += pipe.flush()
    sc = score(v.truth, [(h.onset_index, h.x, h.y) for h in hits])
    return {
        "detector": sensors.detection.__file__,
        "hits": [[h.onset_index, h.x, h.y] for h in hits],
        "frames": per_frame,
        "score": sc.line(),
        "recall": sc.recall,
        "precision": sc.precision,
    }


def _max_shift(a: list, b: list) -> float:
    """Largest |dx|, |dy| between two equally long lists of [.., x, y, ..] items (inf if lengths differ)."""
    if len(a) != len(b):
        return float("inf")
    return max((max(abs(p[1] - q[1]), abs(p[2] - q[2])) for p, q in zip(a, b)), default=0.0)


def compare_video(a: dict, b: dict, tol: float) -> tuple[bool, str]:
    bad_status = bad_list = 0
    shift = 0.0
    for fa, fb in zip(a["frames"], b["frames"]):
        if fa["status"] != fb["status"]:
            bad_status += 1
            continue
        sa = sorted(fa["spots"], key=lambda s: (round(s[0]), round(s[1])))
        sb = sorted(fb["spots"], key=lambda s: (round(s[0]), round(s[1])))
        ra = sorted(([0] + r[1:]) for r in fa["rejected"])
        rb = sorted(([0] + r[1:]) for r in fb["rejected"])
        reasons_same = collections.Counter(r[0] for r in fa["rejected"]) == collections.Counter(r[0] for r in fb["rejected"])
        d = max(_max_shift([[0] + s[:2] for s in sa], [[0] + s[:2] for s in sb]), _max_shift(ra, rb))
        if d > tol or not reasons_same:
            bad_list += 1
        else:
            shift = max(shift, d)
    hit_shift = _max_shift(a["hits"], b["hits"])
    same_onsets = [h[0] for h in a["hits"]] == [h[0] for h in b["hits"]]
    ok = (len(a["frames"]) == len(b["frames"]) and not bad_status and not bad_list and same_onsets and hit_shift <= tol)
    msg = (f"frames with other status {bad_status}, other spots/rejections {bad_list}, max shift {shift:.2e} px; "
           f"hits {len(a['hits'])} -> {len(b['hits'])}, onsets {'same' if same_onsets else 'DIFFER'}, "
           f"max hit shift {hit_shift:.2e} px\n      before {a['score']}\n      after  {b['score']}")
    return ok, msg


def _seeds(text: str) -> list[int]:
    if "-" in text:
        lo, hi = text.split("-")
        return list(range(int(lo), int(hi) + 1))
    return [int(s) for s in text.split(",")]


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    sub = ap.add_subparsers(dest="cmd", required=True)
    rec = sub.add_parser("record")
    rec.add_argument("out")
    rec.add_argument("--seeds", default="1-9")
    rec.add_argument("--presets", default="plain,shooting,upside_down,busy_room")
    rec.add_argument("--cache", default=None, help="directory for the decoded frames (.npy)")
    cmp_ = sub.add_parser("compare")
    cmp_.add_argument("before")
    cmp_.add_argument("after")
    cmp_.add_argument("--tol-px", type=float, default=1e-3)
    args = ap.parse_args()
    if args.cmd == "record":
        cache = Path(args.cache) if args.cache else None
        out = {}
        for preset in args.presets.split(","):
            for seed in _seeds(args.seeds):
                out[f"{preset}/{seed}"] = r = run_video(preset, seed, cache)
                print(f"{preset:12s} seed {seed}: {r['score']}", flush=True)
                Path(args.out).write_text(json.dumps(out))  # after each video: a long run can be compared early
        return 0
    a, b = (json.loads(Path(p).read_text()) for p in (args.before, args.after))
    all_ok = True
    for key in b:  # what was recorded after (a subset of the videos recorded before, say)
        if key not in a:
            print(f"{key}: not in {args.before}")
            all_ok = False
            continue
        ok, msg = compare_video(a[key], b[key], args.tol_px)
        all_ok &= ok
        print(f"{'same' if ok else 'DIFFERENT':9s} {key}: {msg}")
    return 0 if all_ok else 1


if __name__ == "__main__":
    sys.exit(main())
