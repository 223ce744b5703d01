# Kill-and-resume test protocol: one participant, 10 short trials in a seeded random order.
study: swing_resume
seed: 777
output: "{study}/{participant}/session-{session}.mcap"
display:
  projector_size: [640, 480]
  fps: 60
target:
  plugin: swinging_plate
  params: {pivot_x_px: 320, pivot_y_px: 60}
sensors:
  - plugin: scripted_hits
    settings: {activator_after_s: 0.05, hit_times_s: [0.2], latency_s: 0.03}
participants:
  ids: [P01]
trial:
  activator_delay_s: 0.05
  timeout_s: 0.6
  iti_s: 0.05
screens:
  welcome: {text: "Welcome", duration_s: 0.1}
blocks:
  - name: main
    repetitions: 5
    order: random
    conditions:
      - name: narrow
        params: {amplitude_deg: 20}
      - name: wide
        params: {amplitude_deg: 60}
