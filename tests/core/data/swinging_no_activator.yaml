# Nobody shoots the activator in time (the scripted camera waits 5 s; the
# protocol 0.3 s): the trial is logged as not started, once more, then the
# session ends; the trial stays unfinished for --resume.
study: swing_no_activator
seed: 9
output: "{study}/{participant}.mcap"
display:
  projector_size: [640, 480]
target:
  plugin: swinging_plate
  params: {pivot_x_px: 320, pivot_y_px: 60}
sensors:
  - plugin: scripted_hits
    settings: {activator_after_s: 5.0, hit_times_s: [0.2], latency_s: 0.03}
participants:
  ids: [P01]
trial:
  activator_delay_s: 0.05
  activator_timeout_s: 0.3
  activator_repeats: 1
  timeout_s: 1.0
  iti_s: 0.05
blocks:
  - name: main
    repetitions: 1
