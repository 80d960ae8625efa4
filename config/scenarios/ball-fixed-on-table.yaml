# For cubreachd on the simulator (config/icub-sim.yaml): the robot babbles in front of the
# ball, which `cubreach demo` puts aside meanwhile but a daemon cannot (it is the robot, not
# the world). Here the ball is held in place (a static body), as if glued to the table: a hand
# that brushes it while babbling is stopped by it instead of knocking it out of view.
name: ball-fixed-on-table
description: Red ball held in place on the table in front of the right hand.
table: {top_centre: [0.45, 0.0, 0.55], top_size: [0.6, 1.0]}
ball: {colour: red, radius: 0.04, position: [0.25, -0.10, 0.59], fixed: true}
