# slaim map checkpoint (see include/slaim/io/checkpoint.hpp)
format_version: 1
box_min: [-2.1000000000000001, -1.6000000000000001, -0.10000000000000001]
box_max: [2.1000000000000001, 1.6000000000000001, 2.7000000000000002]
intrinsics: {width: 48, height: 36, fx: 43.299999999999997, fy: 43.299999999999997, cx: 23.5, cy: 17.5}
grid_resolution: 32
keyframes: 2
