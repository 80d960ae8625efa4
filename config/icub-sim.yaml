# cubreachd on the in-process simulator (the `sim` backend, paced to the wall clock, with its
# rendered eye cameras): D3.5's experiment driven from the control socket.
#
#   build/bin/cubreach demo --colours-only --out runs/cubreachd-sim   # its colors.yaml
#   build/bin/cubreachd --config config/icub-sim.yaml
#   build/bin/cubreach ctl --socket /tmp/cubreachd-sim.sock babble 1200   # ~20 min, real time
#   build/bin/cubreach ctl --socket /tmp/cubreachd-sim.sock train
#   build/bin/cubreach ctl --socket /tmp/cubreachd-sim.sock track
#   build/bin/cubreach ctl --socket /tmp/cubreachd-sim.sock reach
#
# A model a demo run learnt can be used instead of babbling and training: point model.file at
# its model.json (and vision.colors at its colors.yaml). Paths are relative to the folder
# cubreachd is started from (here the repository's).
loop:
  period_s: 0.001
realtime:
  # SCHED_FIFO for the loop: on two cores the simulator's physics, its rendering and the
  # vision thread share the machine with it. Without the privilege it warns and runs as
  # SCHED_OTHER (then expect overruns under load).
  priority: 80
logging:
  level: info
robot:
  backend: sim
  options:
    scenario: config/scenarios/ball-fixed-on-table.yaml
    paced: true
    render: true
control:
  socket: /tmp/cubreachd-sim.sock
recording:
  dir: /tmp/cubreachd-sim-recordings
activities:
  # `reach pose FILE` reads only here (a bare name is taken in this folder).
  targets_dir: config/targets
safety:
  # Frames come at 30 Hz and the simulator renders them on a shared machine: 0.1 s (three
  # frames) is too tight there.
  max_vision_age_s: 0.25
cameras:
  backend: robot
vision:
  colors: runs/cubreachd-sim/colors.yaml
  # The ball, then the hand's markers (the scenario's marker names, as `cubreach demo` learns
  # their colours), in the order of controller.hand_markers_m.
  objects:
    - {color: ball, min_likelihood: 0.1, min_area_px: 20}
    - {color: palm, min_likelihood: 0.1, min_area_px: 6}
    - {color: back, min_likelihood: 0.1, min_area_px: 6}
    - {color: fingertips, min_likelihood: 0.1, min_area_px: 6}
    - {color: thumb_side, min_likelihood: 0.1, min_area_px: 6}
    - {color: little_side, min_likelihood: 0.1, min_area_px: 6}
model:
  file: runs/cubreachd-sim/model.json
  adapted_file: runs/cubreachd-sim/model-adapted.json
  dataset: runs/cubreachd-sim/babble.dat
babbling:
  num_poses: 1200
controller:
  # The scenario's head pose (config/scenarios/default.yaml robot.head_deg), where babbling
  # and reaching happen; a loaded model brings its own.
  fixed_head_deg: [-32.0, 0.0, -16.0, -25.0, 0.0, 11.0]
  fixed_wrist_yaw_deg: 0.0
  # The babbling box (babbling.box_min_deg / box_max_deg), where the model is valid.
  arm_box_min_deg: [-33.0, 37.0, 28.0, 70.0, 18.0, -35.0]
  arm_box_max_deg: [-13.0, 57.0, 53.0, 90.0, 45.0, -5.0]
  # The scenario's markers in the hand frame [m], in the vision objects' order.
  hand_markers_m:
    - [0.0, 0.0, -0.003]
    - [-0.01, 0.0, -0.047]
    - [0.08, 0.0, -0.042]
    - [0.0, -0.038, -0.025]
    - [0.02, 0.034, -0.042]
  # The arm's set-points and babbling's poses are checked against the table and the body
  # (docs/control.md, The workspace guard): the table where the simulator has it
  # (config/scenarios/ball-fixed-on-table.yaml, world frame [m]).
  workspace_guard:
    enabled: true
    table: true
    table_top_centre_m: [0.45, 0.0, 0.55]
    table_top_size_m: [0.6, 1.0]
    table_clearance_m: 0.01
    body_clearance_m: 0.02
