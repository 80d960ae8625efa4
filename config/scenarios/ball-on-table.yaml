# D3.5's first experiment: a ball on the table, farther away and to the left of the default.
name: ball-on-table
description: Red ball on the table, 0.4 m ahead; the head looks at it.
robot:
  head_deg: [-16, 0, 0, -27.5, 0, 8]
table: {top_centre: [0.45, 0.0, 0.55], top_size: [0.6, 1.0]}
ball: {colour: red, radius: 0.04, position: [0.40, 0.00, 0.59]}
