"""Log bytes per second and dropped frames with the Foxglove scene on and off, in the same run.

Usage: python benchmarks/bench_scene.py [--participants 1] [--repeat 1]

Runs protocols/pilot.yaml headless (the simulated rig) with the protocol's
`scene:` defaults (640 px JPEG at 5 Hz + annotations every frame) and with
`scene: {image_hz: 0}` (annotations only), alternating, and reports for each:
log bytes per second of session, the bytes on /scene/image, and the
dropped-frame share. Budgets (issue 15): <= 1 MB/s with images on; dropped
frames < 0.1 % (machine-dependent: compare the two lines of the same run).
"""

from __future__ import annotations

import argparse
import json
import os
import subprocess
import sys
import tempfile
from pathlib import Path

import yaml
from mcap.reader import make_reader

REPO = Path(__file__).resolve().parents[1]


def run(protocol: dict, folder: Path) -> dict:
    path = folder / "protocol.yaml"
    path.write_text(yaml.safe_dump(protocol))
    env = {**os.environ, "SDL_VIDEODRIVER": "dummy", "SDL_AUDIODRIVER": "dummy", "PYGAME_HIDE_SUPPORT_PROMPT": "1"}
    done = subprocess.run([sys.executable, "-m", "motorlab.cli", "run", str(path), "--out", str(folder), "--headless"],
                          env=env, capture_output=True, text=True)
    if done.returncode != 0:
        raise SystemExit(done.stderr[-2000:])
    totals = {"bytes": 0, "seconds": 0.0, "image_bytes": 0, "frames": 0, "dropped": 0}
    for log in sorted(folder.rglob("*.mcap")):
        totals["bytes"] += log.stat().st_size
        with open(log, "rb") as fh:
            reader = make_reader(fh)
            stats = reader.get_summary().statistics
            totals["seconds"] += (stats.message_end_time - stats.message_start_time) / 1e9
            for _, channel, message in reader.iter_messages(topics=["/scene/image", "/render/frames"]):
                if channel.topic == "/scene/image":
                    totals["image_bytes"] += len(message.data)
                else:
                    totals["frames"] += 1
                    totals["dropped"] += bool(json.loads(message.data)["dropped"])
    return totals


def frame_loop_cost(frames: int = 600) -> None:
    """Main-thread time of SceneRecorder.frame() per frame (the worker's JPEG work excluded), vs the 60 Hz budget."""
    import time

    import pygame

    from motorlab.api import Shape
    from motorlab.logging import SessionLog
    from motorlab.scheduler.scene import SceneRecorder

    pygame.init()
    surface = pygame.Surface((1280, 720))
    shapes = [Shape(f"plate{i}", 400 + 60 * i, 300, 30) for i in range(1, 6)] + [Shape("activator", 1100, 560, 40, False)]
    with tempfile.TemporaryDirectory() as tmp:
        log = SessionLog(Path(tmp) / "scene.mcap")
        scene = SceneRecorder(log, (1280, 720))
        costs = []
        for k in range(frames):
            pygame.draw.circle(surface, (255, 255, 255), (400 + k % 300, 300), 30)
            a = time.perf_counter_ns()
            scene.frame(surface, k * 16_666_667, shapes, 0, k / 60)
            costs.append(time.perf_counter_ns() - a)
            time.sleep(0.002)
        scene.close()
        log.close()
    costs.sort()
    mean = sum(costs) / len(costs) / 1e6
    print(f"scene work in the frame loop: mean {mean:.3f} ms, p99 {costs[int(0.99 * len(costs))] / 1e6:.3f} ms, "
          f"max {costs[-1] / 1e6:.3f} ms a frame = {100 * mean / 16.667:.2f} % of the 60 Hz frame budget; "
          f"{scene.images_logged} images encoded off the loop")


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--participants", type=int, default=1)
    ap.add_argument("--repeat", type=int, default=1)
    args = ap.parse_args()
    frame_loop_cost()
    base = yaml.safe_load((REPO / "protocols" / "pilot.yaml").read_text())
    base["participants"] = {"count": args.participants, "prefix": "P"}
    variants = {"scene images on (5 Hz)": {}, "images off (annotations only)": {"image_hz": 0}}
    for _ in range(args.repeat):
        for label, scene in variants.items():
            with tempfile.TemporaryDirectory() as tmp:
                t = run({**base, "scene": scene}, Path(tmp))
            rate = t["bytes"] / t["seconds"]
            print(f"{label:32s} {rate / 1e6:6.3f} MB/s of session ({t['bytes'] / 1e6:.2f} MB in {t['seconds']:.0f} s; "
                  f"scene images {t['image_bytes'] / t['seconds'] / 1e3:.0f} kB/s raw JSON)  "
                  f"dropped {t['dropped']} of {t['frames']} frames ({100 * t['dropped'] / max(1, t['frames']):.2f} %)"
                  f"  budget 1 MB/s: {'ok' if rate <= 1e6 else 'OVER'}")


if __name__ == "__main__":
    main()
