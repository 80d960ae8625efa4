# cubreachd on the robot PC of a real iCub of the CAN generation (DSP56F807 boards: MC4/4DC and
# 2BLL, one CAN bus per part, 1 Mbit/s): the right arm (the arm that reaches), the left arm
# (held only), head and torso, the eyes through the `opencv` camera backend, vision, the model,
# the activities, safety and recording.
#
#   ip link set can0 up type can bitrate 1000000     # the same for can1, can2
#   cubreach config check /etc/cubreach/cubreachd.yaml
#   cubreach camera grab --config /etc/cubreach/cubreachd.yaml --count 10   # the eyes work
#   cubreachd --config /etc/cubreach/cubreachd.yaml  # or under systemd (config/systemd/)
#
# SOURCE of every bus, address, encoder factor, zero, limit, PID gain and current limit:
#   robotology/robots-configuration, commit f3caa03b9f6c619b7ac263a3ca32480a215a6121
#   (the template folder last changed in 7993d403bc57c84b2c95e0ca7ccbcb7f403a9cf7):
#     iCubTemplates/iCubTemplateV1_4/conf/icub_right_arm_safe.ini   -> right_arm (joints 0-6)
#     iCubTemplates/iCubTemplateV1_4/conf/icub_left_arm_safe.ini    -> left_arm  (joints 0-6)
#     iCubTemplates/iCubTemplateV1_4/conf/icub_head_torso_safe.ini  -> head (0-5), torso (6-8)
#     iCubTemplates/iCubTemplateV1_4/conf/icub.ini                  -> which file is which part
#     iCubTokyo01/firmwareUpdate.txt (same commit; a real CAN iCub with the same bus layout)
#                                                                   -> board types (2BLL, 4DC)
#   Mapping (CanBusMotionControl): user joint j is hardware axis h = AxisMap[j], on CAN address
#   CanAddresses[h/2], axis h%2; Encoder[j], Zeros[j], JntPosMax/jntPosMin[j], Pid<j>,
#   Currents[j] are per user joint. The arms' AxisMap is 0..7; head_torso's is 0 1 2 3 4 5 6 8 9 7
#   (its joint 9 is unused: hardware axis 7 = address 5 axis 1 carries nothing).
#   The *_safe.ini files (lower currents) rather than icub_*.ini, which differ in the arms only
#   in Encoder 11.375 for 11.38 on joints 0-3, Currents 7000/360/500, and the hand joint 7.
#   Joint 7 of each arm file (hand finger abduction, address 4 axis 1) is not driven here.
#
# BUSES: the robot's files put each part on its own bus (CanDeviceNum): 0 head+torso, 1 left
# arm, 2 right arm, 3/4 legs, 5/6 hands, 7/8/9 skin: ten buses on the PC104's CFW2 board. Only
# 0, 1 and 2 are used here, named can0, can1, can2 after CanDeviceNum. The CFW2 is driven by
# IIT's own `cfw2can` driver, not SocketCAN: these names assume a SocketCAN interface per bus
# (a SocketCAN driver, or one USB-CAN adapter per bus). RENAME them to what `ip link` shows.
# (config/can/icub-right-arm-head.yaml instead puts the right arm on can0, head+torso on can1.)
#
# BEFORE USE:
#   * cubreach sends no CALIBRATE_ENCODER: the boards must have been calibrated since power-up
#     by the robot's own calibrators ([CALIBRATION] of the same files, e.g. yarprobotinterface),
#     and that program stopped, before cubreachd opens the buses.
#   * Zeros of the absolute-encoder joints (arms 0-3) are the template's; a robot's own files
#     may differ (its calibration spreadsheet). Check each joint's sign and zero against
#     yarpmotorgui, one joint at a time, at low speed, before any activity.
#   * Everything marked MEASURE is this robot's and this PC's, not the files'.
#
# Relative paths would be relative to the folder cubreachd starts in; every path here is
# absolute (the systemd unit's user `cubreach` must be able to write /var/lib/cubreach).

loop:
  period_s: 0.005              # control cycle [s]: 200 Hz, the MC4 boards broadcast every 5 ms
  overrun_policy: skip_missed  # after a late cycle keep the phase (the boards' rhythm)
realtime:
  lock_memory: true            # mlockall: no page faults in the loop
  prefault_stack_bytes: 262144 # stack touched before the loop starts [bytes] (default)
  prefault_heap_bytes: 8388608 # heap touched and kept [bytes] (default)
  priority: 80                 # SCHED_FIFO 1-99 (the unit allows up to 95); 0 = normal scheduling
  cpu_affinity: []             # CPUs for the loop thread; MEASURE: an isolated core if the PC has one
logging:
  level: info                  # lowest level written
  console: true                # stderr; under systemd it reaches the journal
  file: ""                     # no log file of its own
  journald: false              # the journal already gets stderr (true would duplicate)
  queue_size: 8192             # messages the async queue holds before dropping the oldest

robot:
  backend: can                 # iCub motor boards on SocketCAN (docs/can.md)
  options:
    startup_timeout_s: 2       # wait for every board's first broadcast before the first cycle [s]
    # Per joint: name; board = CAN address (1-14); axis (0/1 on that address); encoder
    # [ticks/deg, signed] = Encoder; zero_deg [deg] = Zeros (ticks = (deg + zero) * encoder);
    # min_deg/max_deg [deg] = jntPosMin/JntPosMax; max_velocity_deg_s [deg/s]: NOT in the CAN
    # files (they have no velocity limit): cubreach's cap, of which limits.velocity_fraction is
    # used; current_limit [board units, mA] = Currents (SET_CURRENT_LIMIT); pid = Pid<j>
    # (Proportional, Derivative, Integral, Integral limit, PWM limit, scale >>, offset ->
    # kp, kd, ki, integral_limit, output_limit, scale, offset; sent at open, the firmware will
    # not power an axis before it has them). Keys not given take bus_config.h's defaults
    # (reference_speed_deg_s 10: POSITION_MOVE speed until one is set; stiction 0).
    buses:
      # ---- CanDeviceNum 0: head and torso (icub_head_torso_safe.ini, CanAddresses 1 2 3 5 6)
      - interface: can0                 # MEASURE: the SocketCAN name of the head/torso bus
        command_period_s: 0.005         # set-points go out once per 5 ms, latest value wins [s]
        silence_periods: 3              # POSITION missing for 3 broadcast periods = silent board
        max_bus_load: 0.70              # start-up refuses more than 70 % worst-case bus load
        reply_timeout_s: 0.3            # wait for a GET_* reply at open [s] (CanTimeout 300)
        status_timeout_s: 0.1           # a mode change confirmed by STATUS within [s] (default)
        velocity_shift: 8               # SET_VEL_SHIFT ([VELOCITY] Shifts 8)
        velocity_timeout_ms: 100        # SET_VEL_TIMEOUT [ms] ([VELOCITY] Timeout 100)
        position_move_every_cycle: false  # POSITION_MOVE only when the target changes
        tx_queue_frames: 256            # frames kept while the kernel refuses them
        communication_fault_cycles: 10  # command periods in a row undelivered = fault
        record: ""                      # candump log of all traffic; empty = off
        # What cubreach reads (broadcast_pos, broadcast_fault, broadcast_overflow of the file);
        # the file's broadcast_canprint (debug text) is left off: cubreach does not use it.
        broadcast: {position: true, status: true, overflow: true, pid_val: false, current: false,
                    print: false, velocity: false, pid_error: false, additional_status: false}
        # Torso: 2BLL boards at 5 and 6 (iCubTokyo01/firmwareUpdate.txt, bus 0); they broadcast
        # every 4 ms. Head boards 1-3 are left as MC4 (5 ms): the V1.4 head's board types are
        # not in the files (Tokyo01's newer head has a 2BLLDC at 1, a 4DC at 2).
        boards: [{address: 5, type: bll}, {address: 6, type: bll}]
        groups:
          head:
            joints:
              - {name: neck_pitch, board: 1, axis: 0, encoder: -1951.29, zero_deg: 40, min_deg: -39, max_deg: 24, max_velocity_deg_s: 100, current_limit: 800,
                 pid: {kp: 50, kd: 500, ki: 1, integral_limit: 1333, output_limit: 1333, scale: 4, offset: 0}}
              - {name: neck_roll, board: 1, axis: 1, encoder: -1951.29, zero_deg: 47, min_deg: -47, max_deg: 47, max_velocity_deg_s: 100, current_limit: 800,
                 pid: {kp: 50, kd: 500, ki: 1, integral_limit: 1333, output_limit: 1333, scale: 4, offset: 0}}
              - {name: neck_yaw, board: 2, axis: 0, encoder: -1399.46, zero_deg: 55.45, min_deg: -52, max_deg: 52, max_velocity_deg_s: 100, current_limit: 800,
                 pid: {kp: 100, kd: 700, ki: 2, integral_limit: 1333, output_limit: 1333, scale: 4, offset: 0}}
              - {name: eyes_tilt, board: 2, axis: 1, encoder: -1093.33, zero_deg: -38.4, min_deg: -44, max_deg: 19, max_velocity_deg_s: 200, current_limit: 485,
                 pid: {kp: 40, kd: 400, ki: 1, integral_limit: 1333, output_limit: 1333, scale: 4, offset: 0}}
              - {name: eyes_version, board: 3, axis: 0, encoder: -586.66, zero_deg: 47.35, min_deg: -30, max_deg: 30, max_velocity_deg_s: 200, current_limit: 485,
                 pid: {kp: 100, kd: 1000, ki: 1, integral_limit: 1333, output_limit: 1333, scale: 4, offset: 0}}
              - {name: eyes_vergence, board: 3, axis: 1, encoder: 293.33, zero_deg: 8.96, min_deg: 0, max_deg: 50, max_velocity_deg_s: 200, current_limit: 485,
                 pid: {kp: 100, kd: 1000, ki: 1, integral_limit: 1333, output_limit: 1333, scale: 4, offset: 0}}
          torso:                        # board order yaw, roll, pitch (file joints 6, 7, 8)
            joints:
              - {name: torso_yaw, board: 5, axis: 0, encoder: 11.375, zero_deg: 180, min_deg: -50, max_deg: 50, max_velocity_deg_s: 50, current_limit: 3000,
                 pid: {kp: 32000, kd: 6000, ki: 60, integral_limit: 1333, output_limit: 1333, scale: 13, offset: 0}}
              - {name: torso_roll, board: 6, axis: 0, encoder: 11.375, zero_deg: 180, min_deg: -30, max_deg: 30, max_velocity_deg_s: 50, current_limit: 3000,
                 pid: {kp: 32000, kd: 6000, ki: 60, integral_limit: 1333, output_limit: 1333, scale: 13, offset: 0}}
              - {name: torso_pitch, board: 6, axis: 1, encoder: 11.375, zero_deg: 180, min_deg: -22, max_deg: 70, max_velocity_deg_s: 50, current_limit: 3000,
                 pid: {kp: 32000, kd: 6000, ki: 60, integral_limit: 1333, output_limit: 1333, scale: 13, offset: 0}}

      # ---- CanDeviceNum 1: left arm (icub_left_arm_safe.ini, CanAddresses 1 2 3 4). Held only:
      # cubreachd reaches with right_arm; this group is enabled, held (hold/FAULT/shutdown) or
      # idled with the others and goes through the same limits:, but no activity moves it and
      # the workspace guard does not check it.
      - interface: can1                 # MEASURE: the SocketCAN name of the left-arm bus
        command_period_s: 0.005         # as can0
        silence_periods: 3
        max_bus_load: 0.70
        reply_timeout_s: 0.3
        status_timeout_s: 0.1
        velocity_shift: 8
        velocity_timeout_ms: 100
        position_move_every_cycle: false
        tx_queue_frames: 256
        communication_fault_cycles: 10
        record: ""
        broadcast: {position: true, status: true, overflow: true, pid_val: false, current: false,
                    print: false, velocity: false, pid_error: false, additional_status: false}
        # Shoulder and elbow on 2BLL boards at 1 and 2, the wrist on a 4DC at 3/4
        # (iCubTokyo01/firmwareUpdate.txt, bus 1).
        boards: [{address: 1, type: bll}, {address: 2, type: bll}]
        groups:
          left_arm:
            joints:
              - {name: l_shoulder_pitch, board: 1, axis: 0, encoder: -11.38, zero_deg: -180, min_deg: -95.5, max_deg: 10, max_velocity_deg_s: 100, current_limit: 3000,
                 pid: {kp: 32000, kd: 50, ki: 60, integral_limit: 1333, output_limit: 1333, scale: 13, offset: 0}}
              - {name: l_shoulder_roll, board: 1, axis: 1, encoder: -11.38, zero_deg: -315, min_deg: 0, max_deg: 160.8, max_velocity_deg_s: 100, current_limit: 3000,
                 pid: {kp: 32000, kd: 50, ki: 60, integral_limit: 1333, output_limit: 1333, scale: 13, offset: 0}}
              - {name: l_shoulder_yaw, board: 2, axis: 0, encoder: -11.38, zero_deg: 24.26, min_deg: -37, max_deg: 80, max_velocity_deg_s: 100, current_limit: 3000,
                 pid: {kp: 10000, kd: 0, ki: 10, integral_limit: 1333, output_limit: 1333, scale: 13, offset: 0}}
              - {name: l_elbow, board: 2, axis: 1, encoder: -11.38, zero_deg: -180, min_deg: 15, max_deg: 106, max_velocity_deg_s: 100, current_limit: 3000,
                 pid: {kp: 32000, kd: 20, ki: 60, integral_limit: 1333, output_limit: 1333, scale: 13, offset: 0}}
              - {name: l_wrist_prosup, board: 3, axis: 0, encoder: -706.67, zero_deg: 90, min_deg: -90, max_deg: 90, max_velocity_deg_s: 100, current_limit: 450,
                 pid: {kp: 200, kd: 1000, ki: 1, integral_limit: 1333, output_limit: 1333, scale: 6, offset: 0}}
              - {name: l_wrist_pitch, board: 3, axis: 1, encoder: -978.46, zero_deg: -20, min_deg: -90, max_deg: 0, max_velocity_deg_s: 100, current_limit: 800,
                 pid: {kp: 100, kd: 100, ki: 2, integral_limit: 1333, output_limit: 1333, scale: 6, offset: 0}}
              - {name: l_wrist_yaw, board: 4, axis: 0, encoder: -978.46, zero_deg: -52, min_deg: -20, max_deg: 40, max_velocity_deg_s: 100, current_limit: 800,
                 pid: {kp: 100, kd: 100, ki: 2, integral_limit: 1333, output_limit: 1333, scale: 6, offset: 0}}

      # ---- CanDeviceNum 2: right arm (icub_right_arm_safe.ini, CanAddresses 1 2 3 4), the arm
      # that babbles and reaches. Its own factors: positive where the left arm's are negative,
      # and its own zeros (180 45 245.74 180 90 -20 -52).
      - interface: can2                 # MEASURE: the SocketCAN name of the right-arm bus
        command_period_s: 0.005         # as can0
        silence_periods: 3
        max_bus_load: 0.70
        reply_timeout_s: 0.3
        status_timeout_s: 0.1
        velocity_shift: 8
        velocity_timeout_ms: 100
        position_move_every_cycle: false
        tx_queue_frames: 256
        communication_fault_cycles: 10
        record: ""
        broadcast: {position: true, status: true, overflow: true, pid_val: false, current: false,
                    print: false, velocity: false, pid_error: false, additional_status: false}
        # As the left arm (iCubTokyo01/firmwareUpdate.txt, bus 2).
        boards: [{address: 1, type: bll}, {address: 2, type: bll}]
        groups:
          right_arm:
            joints:
              - {name: r_shoulder_pitch, board: 1, axis: 0, encoder: 11.38, zero_deg: 180, min_deg: -95.5, max_deg: 10, max_velocity_deg_s: 100, current_limit: 3000,
                 pid: {kp: 32000, kd: 50, ki: 60, integral_limit: 1333, output_limit: 1333, scale: 13, offset: 0}}
              - {name: r_shoulder_roll, board: 1, axis: 1, encoder: 11.38, zero_deg: 45, min_deg: 0, max_deg: 161, max_velocity_deg_s: 100, current_limit: 3000,
                 pid: {kp: 32000, kd: 50, ki: 60, integral_limit: 1333, output_limit: 1333, scale: 13, offset: 0}}
              - {name: r_shoulder_yaw, board: 2, axis: 0, encoder: 11.38, zero_deg: 245.74, min_deg: -37, max_deg: 80, max_velocity_deg_s: 100, current_limit: 3000,
                 pid: {kp: 10000, kd: 0, ki: 10, integral_limit: 1333, output_limit: 1333, scale: 13, offset: 0}}
              - {name: r_elbow, board: 2, axis: 1, encoder: 11.38, zero_deg: 180, min_deg: 15, max_deg: 106, max_velocity_deg_s: 100, current_limit: 3000,
                 pid: {kp: 32000, kd: 20, ki: 60, integral_limit: 1333, output_limit: 1333, scale: 13, offset: 0}}
              - {name: r_wrist_prosup, board: 3, axis: 0, encoder: 706.67, zero_deg: 90, min_deg: -90, max_deg: 90, max_velocity_deg_s: 100, current_limit: 450,
                 pid: {kp: 200, kd: 1000, ki: 1, integral_limit: 1333, output_limit: 1333, scale: 6, offset: 0}}
              - {name: r_wrist_pitch, board: 3, axis: 1, encoder: 978.46, zero_deg: -20, min_deg: -90, max_deg: 0, max_velocity_deg_s: 100, current_limit: 800,
                 pid: {kp: 100, kd: 100, ki: 2, integral_limit: 1333, output_limit: 1333, scale: 6, offset: 0}}
              - {name: r_wrist_yaw, board: 4, axis: 0, encoder: 978.46, zero_deg: -52, min_deg: -20, max_deg: 40, max_velocity_deg_s: 100, current_limit: 800,
                 pid: {kp: 100, kd: 100, ki: 2, integral_limit: 1333, output_limit: 1333, scale: 6, offset: 0}}

control:
  socket: /run/cubreach/cubreachd.sock  # the unit's RuntimeDirectory; mode 0660
  group: ""                    # MEASURE: a group allowed on the socket (it must exist: getgrnam)
  max_clients: 8               # connections served at once
  idle_timeout_s: 60           # a silent connection is closed [s]
  request_timeout_s: 5         # a request line begun must end within [s]

safety:
  max_vision_age_s: 0.1        # while reaching, an older frame faults [s]: three 30 Hz frames
  overrun_streak: 5            # this many overrunning cycles in a row fault
  model_output_bound: 10000    # a model output beyond +/- this [px] faults
  safe_state: hold             # FAULT holds the arms in position (idle would let them fall)

limits:                        # every group's set-points (tunable: SIGHUP / ctl reload)
  position_margin_deg: 3       # set-points stay this far inside each joint's limits [deg]
  velocity_fraction: 0.5       # of each joint's max_velocity_deg_s
  max_velocity_deg_s: 30       # absolute cap [deg/s]: half the simulator's 60 for a real arm

recording:
  dir: /var/lib/cubreach/recordings  # `record start` folders go here (writable by the daemon)
  every_n_cycles: 1            # every cycle (200 Hz)

cameras:
  backend: opencv              # the eyes as two OpenCV sources (docs/cameras.md)
  options:
    # MEASURE: the devices of the left and right eye. The CAN iCub's eyes are Dragonfly2
    # FireWire cameras (conf/camera/dragonfly2_config_*.ini), which are not V4L2 devices: give
    # V4L2 devices (a v4l2loopback bridge, other cameras) or a GStreamer pipeline (api below).
    left: /dev/video0
    right: /dev/video1
    api: v4l2                  # v4l2 | gstreamer | ffmpeg | images | any
    width: 320                 # [px] the robot's camera files' 320x240 at 30 fps
    height: 240                # [px]
    fps: 30                    # [1/s]
    fourcc: ""                 # pixel format asked; empty = the device's default
    # MEASURE: the stereo file `cubreach camera calibrate --config THIS --out ...` writes
    # (one file for both eyes, at 320x240). Empty would mean the nominal fx = fy = 257.34.
    left_calibration: /etc/cubreach/stereo.yml
    right_calibration: /etc/cubreach/stereo.yml
    reopen_period_s: 1         # after a failure, open again at most this often [s]

vision:
  # MEASURE: the colour database learnt on this robot's images of its ball and hand markers
  # (`cubreach camera grab --save DIR`, then `cubreach vision learn-color`).
  colors: /var/lib/cubreach/colors.yaml
  # The ball, then the five hand markers in the model's order; colour names of the database
  # (MEASURE: as you named them); min_likelihood: colour likelihood a pixel needs (0-1);
  # min_area_px: smaller blobs are ignored [px].
  objects:
    - {color: ball, min_likelihood: 0.1, min_area_px: 20}
    - {color: palm, min_likelihood: 0.1, min_area_px: 6}
    - {color: back, min_likelihood: 0.1, min_area_px: 6}
    - {color: fingertips, min_likelihood: 0.1, min_area_px: 6}
    - {color: thumb_side, min_likelihood: 0.1, min_area_px: 6}
    - {color: little_side, min_likelihood: 0.1, min_area_px: 6}
  method: edfe                 # ellipse fitter
  search_windows: true         # search around the controller's predictions
  window_half_size_px: 40      # half a search window's side [px]
  grab_timeout_s: 0.2          # longest wait for a pair [s]

model:
  file: /var/lib/cubreach/model.json            # loaded at start if present, written by `train`
  adapted_file: /var/lib/cubreach/model-adapted.json  # the online-adapted model, kept across runs
  dataset: /var/lib/cubreach/babble.dat         # `babble` appends, `train` trains on it
  training:                    # the demo's recipe (defaults)
    radius: 0.3                # subtractive clustering radius (unit hyperbox)
    epochs: 20                 # hybrid-rule epochs
    check_fraction: 0.2        # poses held out
    max_rules: 60              # rules per network at most
    seed: 1                    # held-out split
  adapt_online: true           # RLS on what the eyes see while reaching
  locate_unseen_markers: true  # train also on markers located from the seen ones

controller:
  arm_side: right              # the only side cubreachd accepts (daemon_config.cc)
  # Head pose of babbling and reaching, board order [deg] (neck pitch/roll/yaw, eyes tilt/
  # version/vergence): the simulator's; choose one that sees the table. A model brings its own.
  fixed_head_deg: [-32.0, 0.0, -16.0, -25.0, 0.0, 11.0]
  fixed_wrist_yaw_deg: 0.0     # wrist yaw held [deg] (= babbling.wrist_yaw_deg)
  torso_deg: [0.0, 0.0, 0.0]   # used only without a torso group; here the torso is measured
  arm_box_min_deg: [-33.0, 37.0, 28.0, 70.0, 18.0, -35.0]  # the servo's box = babbling box [deg]
  arm_box_max_deg: [-13.0, 57.0, 53.0, 90.0, 45.0, -5.0]
  arm_limits: {position_margin_deg: 3, velocity_fraction: 0.5, max_velocity_deg_s: 30}   # as limits:
  head_limits: {position_margin_deg: 3, velocity_fraction: 0.5, max_velocity_deg_s: 30}  # as limits:
  servo:
    max_velocity_deg_s: 30     # cap on a joint's step speed [deg/s] (default)
    timeout_s: 30              # a servo gives up after [s] (default)
  gaze:
    max_velocity_deg_s: 30     # cap on a head joint's speed [deg/s]: the limits' cap
  contact_error_deg: 10        # an arm joint this far behind its set-point = contact: stop [deg]
  # MEASURE: the marker centres in the hand frame [m], in vision.objects' marker order (these
  # are the simulator's hand). [] turns locating unseen markers off.
  hand_markers_m:
    - [0.0, 0.0, -0.003]
    - [-0.01, 0.0, -0.047]
    - [0.08, 0.0, -0.042]
    - [0.0, -0.038, -0.025]
    - [0.02, 0.034, -0.042]
  ball_target:
    ball_radius_m: 0.04        # MEASURE: the ball's radius [m]
    marker_radius_m: 0.009     # MEASURE: the palm marker's radius [m]
    clearance_m: 0.01          # gap left between palm marker and ball [m]
    standoff_m: 0.03           # the palm comes in through a waypoint this much farther out [m]
  # The arm's set-points and babbling's paths checked against the table and the body. World
  # frame [m]: x forward, y to the robot's left, z up, origin 0.5976 m below the root frame's
  # (torso pitch axis) and 0.026 m in front of it: x = -x_root - 0.026, y = -y_root,
  # z = z_root + 0.5976.
  workspace_guard:
    enabled: true
    table: true                # there is a table in front of the robot
    table_top_centre_m: [0.45, 0.0, 0.55]  # MEASURE: the table top's centre (the simulator's)
    table_top_size_m: [0.6, 1.0]           # MEASURE: its size along x and y [m]
    table_clearance_m: 0.01    # the arm's covers keep this far from the table [m]
    body_clearance_m: 0.02     # forearm and hand keep this far from chest and head [m]
    path_step_deg: 3           # a babbling move is checked every [deg]

activities:
  reach_timeout_s: 30          # a reach still running after this fails [s]
  servo_from_box_centre: true  # start tracking and servoing from the box's centre
  predict_reach: true          # refuse a reach the model's rollout does not reach
  unreachable_px: 10           # ... stalling this far short [px]
  targets_dir: /var/lib/cubreach/targets  # the only folder `reach pose FILE` reads

babbling:
  box_min_deg: [-33.0, 37.0, 28.0, 70.0, 18.0, -35.0]  # joint box q0..q5 [deg] (D3.5's)
  box_max_deg: [-13.0, 57.0, 53.0, 90.0, 45.0, -5.0]
  limit_margin_deg: 5          # the box clipped to the joint limits less this [deg]
  wrist_yaw_deg: 0.0           # wrist yaw held [deg]
  sampling: sobol              # low-discrepancy pose sequence
  num_poses: 1200              # poses of a `babble` without a count (as the simulator's)
  reference_speed_deg_s: 30    # longest joint's move speed [deg/s]: the limits' cap
  contact_error_deg: 10        # a joint this far behind while moving: back off, skip [deg]
  settle_s: 0.08               # every joint still this long before a capture [s] (default)
  capture_timeout_s: 1         # no usable frame after this: the pose is skipped [s]
