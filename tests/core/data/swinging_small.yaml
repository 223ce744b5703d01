# Small protocol for the runtime tests: the example plugin + the scripted hit source.
study: swing_test
seed: 12345
output: "{study}/{participant}/session-{session}.mcap"
display:
  fullscreen: false
  projector_size: [640, 480]
  fps: 60
target:
  plugin: swinging_plate
  params:
    pivot_x_px: 320
    pivot_y_px: 60
    length_m: 1.2
sensors:
  - plugin: scripted_hits
    settings:
      activator_after_s: 0.05
      hit_times_s: [0.25]
      latency_s: 0.04
participants:
  ids: [P01, P02]
counterbalance:
  method: latin_square
  blocks: [fast, slow]
trial:
  activator_delay_s: 0.05
  timeout_s: 1.0
  iti_s: 0.05
  end_condition: all_down
screens:
  welcome:
    text: "Welcome"
    duration_s: 0.05
  between_blocks:
    text: "Break before {next_block}"
    duration_s: 0.05
blocks:
  - name: practice
    practice: true
    repetitions: 1
  - name: fast
    repetitions: 1
    order: random
    conditions:
      - name: short
        activator_delay_s: 0.02
      - name: swing-wide
        params: {amplitude_deg: 60}
  - name: slow
    repetitions: 1
    conditions:
      - name: damped
        params: {damping_per_s: 2.0}
