# lvs6d default preset: the LVS6D camera (UniPR, CVPR 2026) over a procedural tabletop.
# Every key is documented in docs/configuration.md; unknown keys are an error.
camera:
  width_px: 1920
  height_px: 1200
  fx_px: 1437.195
  fy_px: 1437.195
  cx_px: 955.626
  cy_px: 592.371
  baseline_m: 0.13
  distance_m: [0.5, 1.2]
  elevation_deg: [35.0, 75.0]
  look_at_jitter_m: 0.05
  roll_deg: 5.0
  min_in_view_fraction: 0.9
scene:
  objects_min: 3
  objects_max: 12
  frames_per_scene: 4
  table_size_m: [0.8, 1.6]
  table_aspect: [0.5, 1.0]
  placement_radius_m: 0.22
  min_gap_m: 0.005
objects:
  catalogue: procedural
  catalogue_seed: 0
  instances_per_category: 8
  categories: []
render:
  renderer: auto
  gl: auto
  environment: procedural
  blender:            # the Blender / Cycles backend's own settings (docs/configuration.md)
    samples: 64
output:
  split: train
  depth_scale: 0.1
splits:
  unseen_fraction: 0.2
  hdri_test_fraction: 0.2
  seed: 0
  subset_method: tertiles
