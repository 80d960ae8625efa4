# cubreachd on the iCub: right arm on can0, head and torso on can1 (1 Mbit/s).
#
# Encoder factors [ticks/deg], zeros [deg] and CAN addresses are those of the reference robot
# files (robotology/robots-configuration, iCubTemplates/iCubTemplateV1_4):
#   right_arm  <- icub_right_arm_safe.ini, joints 0-6 (CanAddresses 1 2 3 4; joint j on address
#                 CanAddresses[j/2], axis j%2): its own encoder factors and zeros (this file
#                 carried the left arm's until 2026-12-24). config/icub.yaml is the whole
#                 robot PC's config (three buses, the left arm too); this one is a bus config
#                 of two.
#   head/torso <- icub_head_torso_safe.ini (CanAddresses 1 2 3 5 6, AxisMap 0 1 2 3 4 5 6 8 9 7;
#                 user joint j on hardware axis AxisMap[j], i.e. address CanAddresses[h/2],
#                 axis h%2; joint 9 is unused).
# Arm limits are the file's JntPosMin/JntPosMax; head and torso limits come from the iCub
# documentation (they are not in the reference excerpt). PID gains are the defaults of
# drivers/icub_can/bus_config.h (the firmware only needs them to be set before it powers up).
# Bring the buses up first: ip link set can0 up type can bitrate 1000000 (same for can1).
loop:
  period_s: 0.005          # 200 Hz: the boards broadcast every 5 ms
realtime:
  priority: 0
logging:
  level: info
robot:
  backend: can
  options:
    buses:
      - interface: can0
        command_period_s: 0.005
        silence_periods: 3
        max_bus_load: 0.70
        groups:
          right_arm:
            joints:
              - {name: r_shoulder_pitch, board: 1, axis: 0, encoder: 11.38, zero_deg: 180, min_deg: -95.5, max_deg: 10, max_velocity_deg_s: 100}
              - {name: r_shoulder_roll, board: 1, axis: 1, encoder: 11.38, zero_deg: 45, min_deg: 0, max_deg: 160.8, max_velocity_deg_s: 100}
              - {name: r_shoulder_yaw, board: 2, axis: 0, encoder: 11.38, zero_deg: 245.74, min_deg: -37, max_deg: 80, max_velocity_deg_s: 100}
              - {name: r_elbow, board: 2, axis: 1, encoder: 11.38, zero_deg: 180, min_deg: 15, max_deg: 106, max_velocity_deg_s: 100}
              - {name: r_wrist_prosup, board: 3, axis: 0, encoder: 706.67, zero_deg: 90, min_deg: -90, max_deg: 90, max_velocity_deg_s: 100}
              - {name: r_wrist_pitch, board: 3, axis: 1, encoder: 978.46, zero_deg: -20, min_deg: -90, max_deg: 0, max_velocity_deg_s: 100}
              - {name: r_wrist_yaw, board: 4, axis: 0, encoder: 978.46, zero_deg: -52, min_deg: -20, max_deg: 40, max_velocity_deg_s: 100}
      - interface: can1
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
