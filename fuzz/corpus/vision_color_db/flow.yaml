format: cubreach-color-database
version: 1
colors: [{name: a, hue_bins: 1, saturation_bins: 2, histogram: [[0.5, 1]]}, {name: b, hue_bins: 2, saturation_bins: 1, value_min: 10, histogram: [[1], [0.25]]}]
