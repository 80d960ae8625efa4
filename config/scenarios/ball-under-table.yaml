# D3.5 Fig. 5: the ball under the table, seen past the table's near edge.
name: ball-under-table
description: Red ball on the floor under the table; the head looks down past the table's edge.
robot:
  head_deg: [-34, 0, -6, -35, -2, 4]
table: {top_centre: [0.55, 0.0, 0.55], top_size: [0.6, 1.0]}
ball: {colour: red, radius: 0.04, position: [0.40, -0.05, 0.04]}
