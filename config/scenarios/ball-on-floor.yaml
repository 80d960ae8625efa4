# D3.5 Fig. 7: no table, the ball on the floor in front of the robot.
name: ball-on-floor
description: Red ball on the floor 0.55 m ahead, no table.
robot:
  head_deg: [-36, 0, -6, -25, 0, 4]
table: {enabled: false}
ball: {colour: red, radius: 0.04, position: [0.55, -0.10, 0.04]}
