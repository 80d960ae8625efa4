# cubreachd on the simulated robot PC (issue 8, "Simulated vcan bring-up"): the `can` backend
# on vcan0 (right arm) and vcan1 (head, torso), where `cubreach sim --can vcan0,vcan1` serves
# the virtual iCub boards in front of the ODE simulator. The buses are those of
# config/can/vcan-right-arm-head.yaml, the simulator's default --can-config (the same boards,
# addresses, encoder factors and limits; tests/daemon/sim_vcan_test.cc checks the two agree).
#
#   scripts/sim-vcan-bringup.sh         # vcan up, the simulator, this daemon (docs/daemon.md)
#
# control.socket and recording.dir are left at their defaults here (/run/cubreach/...,
# /var/lib/cubreach/...); the bring-up script and the tests append their own, so that the
# daemon runs as an ordinary user.
loop:
  period_s: 0.005          # 200 Hz: the boards broadcast every 5 ms
realtime:
  priority: 0
logging:
  level: info
# The simulator's rendered pairs, from its shared-memory ring (`cubreach sim --shm
# /cubreach-sim`, drivers/shm_camera), stamped on CLOCK_MONOTONIC like the boards' frames.
cameras:
  backend: shm
  options: {name: /cubreach-sim}
safety:
  # 30 Hz frames rendered on a shared machine: three frames (0.1 s) is too tight there.
  max_vision_age_s: 0.25
# Babbling, training, tracking and reaching as on the in-process simulator
# (config/icub-sim.yaml, docs/daemon.md "Activities"); the colours from
# `cubreach demo --colours-only --out runs/sim-vcan` (the bring-up script makes them). Paths are
# relative to the folder cubreachd is started from (the script starts it in the repository).
vision:
  colors: runs/sim-vcan/colors.yaml
  objects:
    - {color: ball, min_likelihood: 0.1, min_area_px: 20}
    - {color: palm, min_likelihood: 0.1, min_area_px: 6}
    - {color: back, min_likelihood: 0.1, min_area_px: 6}
    - {color: fingertips, min_likelihood: 0.1, min_area_px: 6}
    - {color: thumb_side, min_likelihood: 0.1, min_area_px: 6}
    - {color: little_side, min_likelihood: 0.1, min_area_px: 6}
model:
  file: runs/sim-vcan/model.json
  adapted_file: runs/sim-vcan/model-adapted.json
  dataset: runs/sim-vcan/babble.dat
babbling:
  num_poses: 1200
controller:
  fixed_head_deg: [-32.0, 0.0, -16.0, -25.0, 0.0, 11.0]
  fixed_wrist_yaw_deg: 0.0
  arm_box_min_deg: [-33.0, 37.0, 28.0, 70.0, 18.0, -35.0]
  arm_box_max_deg: [-13.0, 57.0, 53.0, 90.0, 45.0, -5.0]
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
robot:
  backend: can
  options:
    buses:
      - interface: vcan0
        command_period_s: 0.005
        silence_periods: 3
        max_bus_load: 0.70
        groups:
          right_arm:
            joints:
              - {name: r_shoulder_pitch, board: 1, axis: 0, encoder: -11.38, zero_deg: -180, min_deg: -95.5, max_deg: 10, max_velocity_deg_s: 100}
              - {name: r_shoulder_roll, board: 1, axis: 1, encoder: -11.38, zero_deg: -315, min_deg: 0, max_deg: 160.8, max_velocity_deg_s: 100}
              - {name: r_shoulder_yaw, board: 2, axis: 0, encoder: -11.38, zero_deg: 24.26, min_deg: -37, max_deg: 80, max_velocity_deg_s: 100}
              - {name: r_elbow, board: 2, axis: 1, encoder: -11.38, zero_deg: -180, min_deg: 15, max_deg: 106, max_velocity_deg_s: 100}
              - {name: r_wrist_prosup, board: 3, axis: 0, encoder: -706.67, zero_deg: 90, min_deg: -90, max_deg: 90, max_velocity_deg_s: 100}
              - {name: r_wrist_pitch, board: 3, axis: 1, encoder: -978.46, zero_deg: -20, min_deg: -90, max_deg: 0, max_velocity_deg_s: 100}
              - {name: r_wrist_yaw, board: 4, axis: 0, encoder: -978.46, zero_deg: -52, min_deg: -20, max_deg: 40, max_velocity_deg_s: 100}
      - interface: vcan1
        command_period_s: 0.005
        silence_periods: 3
        max_bus_load: 0.70
        groups:
          head:
            joints:
              - {name: neck_pitch, board: 1, axis: 0, encoder: -1951.29, zero_deg: 40, min_deg: -40, max_deg: 30, max_velocity_deg_s: 100}
              - {name: neck_roll, board: 1, axis: 1, encoder: -1951.29, zero_deg: 47, min_deg: -70, max_deg: 60, max_velocity_deg_s: 100}
              - {name: neck_yaw, board: 2, axis: 0, encoder: -1399.46, zero_deg: 55.45, min_deg: -55, max_deg: 55, max_velocity_deg_s: 100}
              - {name: eyes_tilt, board: 2, axis: 1, encoder: -1093.33, zero_deg: -38.4, min_deg: -35, max_deg: 15, max_velocity_deg_s: 200}
              - {name: eyes_version, board: 3, axis: 0, encoder: -586.66, zero_deg: 47.35, min_deg: -50, max_deg: 50, max_velocity_deg_s: 200}
              - {name: eyes_vergence, board: 3, axis: 1, encoder: 293.33, zero_deg: 8.96, min_deg: 0, max_deg: 90, max_velocity_deg_s: 200}
          torso:
            joints:
              - {name: torso_yaw, board: 5, axis: 0, encoder: 11.375, zero_deg: 180, min_deg: -50, max_deg: 50, max_velocity_deg_s: 50}
              - {name: torso_roll, board: 6, axis: 0, encoder: 11.375, zero_deg: 180, min_deg: -30, max_deg: 30, max_velocity_deg_s: 50}
              - {name: torso_pitch, board: 6, axis: 1, encoder: 11.375, zero_deg: 180, min_deg: -10, max_deg: 70, max_velocity_deg_s: 50}
