"""Latency compensation end to end: a plate moving 2000 px/s, a camera 100 ms late."""

import numpy as np

from sensors.frames import Frame
from sensors.pipeline import LaserPipeline
from sensors.synthetic_views import SpotScene

FPS, EXPOSURE, DELAY = 60.0, 0.004, 0.100  # frame rate, exposure, light -> exposure-midpoint-estimate delay
SPEED, RADIUS = 2000.0, 30.0  # plate speed (projector px/s) and hit radius
H = np.array([[2.0, 0.0, 0.0], [0.0, 2.0, 0.0], [0.0, 0.0, 1.0]])  # camera px -> projector px


def plate_x(t):
    return 100.0 + SPEED * t  # projector px, y fixed at 500


def test_fast_plate_scored_at_hit_time_not_arrival_time():
    rng = np.random.default_rng(5)
    scene = SpotScene(noise_sd=2.0, seed=6, fps=FPS)
    pipe = LaserPipeline(homography=H, latency_s=DELAY)
    shot_frames = [14, 18, 22, 26]  # the plate stays inside the camera view
    shots = {}
    hits = []
    for k in range(32):
        t_mid = k / FPS  # true exposure midpoint (session s)
        spots = []
        if k in shot_frames:
            t_shot = t_mid + rng.uniform(-EXPOSURE / 2, EXPOSURE / 2)  # the pulse lands during the exposure
            shots[k] = t_shot
            # aimed at the plate centre, jittered by 3 px of aim noise, seen in camera px
            spots = [((plate_x(t_shot) + rng.normal(0, 3)) / 2, (500 + rng.normal(0, 3)) / 2, 60.0, 1.3)]
        arrival = t_mid + EXPOSURE / 2 + DELAY  # the camera delivers late
        hits += pipe.process(Frame(scene.frame(k, spots), k, None, int(round(arrival * 1e9)), EXPOSURE))
    hits += pipe.flush()
    assert [h.onset_index for h in hits] == shot_frames
    for h in hits:
        t = h.t_onset_ns * 1e-9
        assert abs(t - shots[h.onset_index]) <= EXPOSURE / 2 + 1e-6
        miss = np.hypot(h.x - plate_x(t), h.y - 500)
        assert miss < RADIUS / 2  # scored: inside the plate, with margin
        # against the plate as it is when the frame arrives, the same shot misses by ~200 px
        late = np.hypot(h.x - plate_x(h.t_arrival_ns * 1e-9), h.y - 500)
        assert late > 150
