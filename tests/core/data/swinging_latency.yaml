# A fast, short pendulum and a slow camera: a hit must be scored where the plate was when it was shot.
study: swing_latency
seed: 9
output: "{study}/{participant}.mcap"
display:
  projector_size: [1280, 720]
target:
  plugin: swinging_plate
  params: {length_m: 0.3, px_per_m: 1000, amplitude_deg: 60, plate_radius_px: 20, pivot_x_px: 640, pivot_y_px: 60}
sensors:
  - plugin: scripted_hits
    settings: {activator_after_s: 0.05, hit_times_s: [0.27], latency_s: 0.1}
participants:
  ids: [P01]
trial:
  activator_delay_s: 0.0
  timeout_s: 1.0
  iti_s: 0.0
blocks:
  - name: main
    repetitions: 2
