# Balls of different colours on the table: the red target and three others of other hues and
# sizes, for colour-database and segmentation tests.
name: balls-of-colours
description: Red target ball and orange, purple and pink balls on the table.
table: {top_centre: [0.45, 0.0, 0.55], top_size: [0.6, 1.0]}
ball: {colour: red, radius: 0.04, position: [0.25, -0.10, 0.59]}
objects:
  - {name: orange_ball, shape: sphere, size: [0.03], position: [0.30, 0.02, 0.58], colour: orange, mass: 0.03}
  - {name: purple_ball, shape: sphere, size: [0.035], position: [0.36, -0.18, 0.585], colour: purple, mass: 0.04}
  - {name: pink_ball, shape: sphere, size: [0.025], position: [0.20, -0.22, 0.575], colour: pink, mass: 0.02}
