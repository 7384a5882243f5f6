dataset: {type: tum, path: data/rgbd_dataset_freiburg1_desk, camera: fr1, stride: 2, depth_scale: 5000, crop: 8}
scene: {box_min: [-2.1, -1.6, -0.1], box_max: [2.1, 1.6, 2.7], cell_size: 0.05, margin: 0.5}
field: {log2_table_size: 12, levels: 8}
loss: {sigma: 0.02, lambda_kl: 1.0, target: gaussian}
coarse_to_fine: max_grid
render: {grid_resolution: 32, z_near: 0.1, z_far: 8}
tracking: {iterations: 2, rays: 128, pyramid_level: 1, constant_velocity: false}
mapping: {keyframe_interval: 2, interval: 2, rays: 256, first_frame_iterations: 40, max_keyframes: 8}
synthetic: {width: 48, height: 36, frames: 4}
