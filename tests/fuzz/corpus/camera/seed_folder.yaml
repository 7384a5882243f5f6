width: 640
height: 480
fx: 615.0
fy: 615.0
cx: 320.0
cy: 240.0
depth_scale: 1000
distortion: [0.1, -0.2, 0.001, 0.002, 0.05]
fps: 30
timestamps: names
