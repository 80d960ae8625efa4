# A yellow ball (the hue of the "fingertips" marker), lit by a warmer key light.
name: ball-yellow-on-table
description: Yellow ball on the table in front of the right hand, warm light.
table: {top_centre: [0.45, 0.0, 0.55], top_size: [0.6, 1.0]}
ball: {colour: yellow, radius: 0.04, position: [0.25, -0.10, 0.59]}
lighting:
  ambient: 0.35
  lights:
    - {direction: [0.2, 0.5, 1.0], diffuse: 0.6, colour: [1.0, 0.92, 0.8]}
