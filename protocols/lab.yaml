# The pilot study on a real rig: NIR laser camera, projector, fullscreen.
# Needs calibration/camera.json next to this file (written by `platform calibrate`);
# `platform validate protocols/lab.yaml` says so until it exists.
study: pilot-lab
description: >
  The pilot design on the laboratory rig: practice, then two main blocks
  whose order is counterbalanced across participants with a Latin square.
seed: 20160614
output: "runs/{study}/{participant}/session-{session}.mcap"

display:
  fullscreen: true
  projector_size: [1280, 720]
  fps: 60
  display_index: 0

target:
  plugin: deathstar
  params:
    initial_hinge_deg: 25.0   # held raised, released at the end of the activator delay (as in pilot.yaml)

sensors:
  - plugin: nir_camera
    settings:
      source: "0"       # camera device index as text ("0" = /dev/video0), or a video file
    calibration: calibration/camera.json
  # Record a Lab Streaming Layer stream (EMG, eye tracker, mocap) on the session clock
  # (docs/lsl.md); uncomment when one is sending:
  # - plugin: lsl_inlet
  #   settings: {name: EMG, resolve_timeout_s: 5}

# Publish the session's events as LSL markers for LabRecorder (off by default; docs/lsl.md):
# lsl: {markers: true, wait_for_recorder_s: 10}

participants:
  ids: [P01, P02, P03, P04]

counterbalance:
  method: latin_square  # main-delay / main-damping in both orders, 2 participants each

trial:
  activator_delay_s: 0.5
  activator_timeout_s: 60.0   # a participant who has not shot the activator by then: trial not started
  activator_repeats: 1        # tried once more, then the session goes on (--resume runs it later)
  timeout_s: 8.0
  iti_s: 1.0
  end_condition: all_down

screens:
  welcome:
    text: "Shoot the activator plate to start each trial, then knock down every plate. Shoot to begin."
    wait_for_hit: true
  between_blocks:
    text: "Take a short break ({blocks_done} of {blocks_total} blocks done). Next: {next_block}. Shoot to continue."
    wait_for_hit: true
  end:
    text: "Thank you, the session is over."
    duration_s: 5.0

blocks:
  - name: practice
    practice: true
    repetitions: 4
    instructions:
      text: "Practice: four trials that do not count."
      duration_s: 3.0

  - name: main-delay
    repetitions: 4
    order: random
    conditions:
      - name: short-delay
        activator_delay_s: 0.3
      - name: long-delay
        activator_delay_s: 1.0

  - name: main-damping
    repetitions: 4
    order: random
    conditions:
      - name: baseline
      - name: high-damping
        params:
          b1: 3.0
          b2: 3.0
