format: cubreach-color-database
version: 1
colors:
  - name: ball
    hue_bins: 3
    saturation_bins: 4
    value_min: 40
    value_max: 255
    pixels: 120
    source: "fuzz seed"
    histogram:
      - [0, 0, 0, 1]
      - [0, 0, 0, 0]
      - [0, 0, 0, 0]
