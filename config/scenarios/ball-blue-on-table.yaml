# D3.5 changed the ball's colour between experiments. A blue ball shares its hue with the
# "back" marker (much smaller), as the vision's largest-blob rule expects.
name: ball-blue-on-table
description: Blue ball on the table in front of the right hand.
table: {top_centre: [0.45, 0.0, 0.55], top_size: [0.6, 1.0]}
ball: {colour: blue, radius: 0.04, position: [0.25, -0.10, 0.59]}
