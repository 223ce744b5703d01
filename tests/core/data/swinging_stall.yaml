# The scripted camera stalls during trial 1's motion: that trial must abort within 1 s and the session go on.
study: swing_stall
seed: 5
output: "{study}/{participant}.mcap"
display:
  projector_size: [640, 480]
target:
  plugin: swinging_plate
  params: {pivot_x_px: 320, pivot_y_px: 60}
sensors:
  - plugin: scripted_hits
    settings: {activator_after_s: 0.05, hit_times_s: [0.2], latency_s: 0.03, stall_trials: [1]}
participants:
  ids: [P01]
trial:
  activator_delay_s: 0.05
  timeout_s: 3.0
  iti_s: 0.05
blocks:
  - name: main
    repetitions: 3
