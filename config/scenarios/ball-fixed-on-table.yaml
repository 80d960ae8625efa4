# For cubreachd on the simulator (config/icub-sim.yaml, config/icub-sim-vcan.yaml). The ball
# is held in place (a static body), as if glued to the table: a hand that meets it is stopped
# by it instead of knocking it out of view. The operator takes it aside for the babbling and
# puts it back for the reaching: `cubreach ctl ball aside|back` on the in-process simulator,
# SIGUSR1/SIGUSR2 to `cubreach sim` behind vcan (docs/sim.md).
name: ball-fixed-on-table
description: Red ball held in place on the table in front of the right hand.
table: {top_centre: [0.45, 0.0, 0.55], top_size: [0.6, 1.0]}
ball: {colour: red, radius: 0.04, position: [0.25, -0.10, 0.59], fixed: true}
