# cubreachd on the fake backend: for trying the daemon and its tools without a robot.
loop:
  period_s: 0.001
realtime:
  priority: 0
logging:
  level: info
robot:
  backend: fake
  options:
    groups:
      right_arm: {num_joints: 7}
      head: {num_joints: 6}
