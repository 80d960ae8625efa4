# The demo's scenario with 640×480 eyes (fx = fy = 514.68, cx = 320, cy = 240: iCub_SIM's
# icubSimEyes_640x480.ini) and a little pixel noise.
name: default-640x480
description: As default, with 640x480 cameras and pixel noise.
seed: 1
table: {top_centre: [0.45, 0.0, 0.55], top_size: [0.6, 1.0]}
ball: {colour: red, radius: 0.04, position: [0.25, -0.10, 0.59]}
cameras: {width: 640, height: 480, noise_stddev: 2.0}
