# Pilot study: runs headless on any machine with the simulated rig
# (synthetic shooter + synthetic NIR camera). Every field: docs/protocols.md.
# Check it without running:  platform validate protocols/pilot.yaml
study: pilot
description: >
  Headless pilot of the Death Star task: a practice block, then a main block
  crossing activator delay with bearing damping.
seed: 20160614
output: "runs/{study}/{participant}/session-{session}.mcap"

display:
  fullscreen: false
  projector_size: [1280, 720]
  fps: 60

target:
  plugin: deathstar
  params:               # Table 1 of Brown (2016) unless a condition overrides it
    # The activator releases the star: it is held raised 25 deg to the right and
    # let go at the end of the activator delay (trial time 0), as the real target's
    # activator sets it swinging. Plates shot during the delay leave the held star,
    # so a long delay lets the shooter take plate 4 before the star moves (as the
    # paper's professionals do) and a short one makes the first shot at a swinging star.
    initial_hinge_deg: 25.0

sensors:
  - plugin: simulated_rig
    settings: {}        # the simulated rig's defaults (synthetic shooter + camera)
    # At start the rig calibrates from a ChArUco board its camera photographs and
    # measures its latency with `platform selftest`'s flash round trip; to use a
    # stored self-test instead:  settings: {latency_file: latency.json}

participants:
  count: 2
  prefix: P             # -> P01, P02

counterbalance:
  method: fixed         # one counterbalanced block only; see lab.yaml for a Latin square

trial:
  activator_delay_s: 0.5
  activator_timeout_s: 10.0   # no activator hit by then: the trial is logged as not started...
  activator_repeats: 1        # ...and tried once more before the session goes on
  timeout_s: 8.0
  iti_s: 1.0
  end_condition: all_down

screens:
  welcome:
    text: "Shoot the activator plate to start each trial, then knock down every plate."
    duration_s: 1.0
  between_blocks:
    text: "Short break. Next: {next_block} ({blocks_done} of {blocks_total} blocks done)."
    duration_s: 1.0
  end:
    text: "Thank you, the session is over."
    duration_s: 1.0

blocks:
  - name: practice
    practice: true
    repetitions: 2      # 2 practice trials with the baseline target
    order: fixed

  - name: main
    repetitions: 2
    order: random       # conditions shuffled within each repetition (seeded)
    conditions:
      - name: short-delay
        activator_delay_s: 0.3
      - name: long-delay
        activator_delay_s: 1.0
      - name: high-damping
        params:
          b1: 3.0       # N m s, about 3x Table 1
          b2: 3.0
