# The LVS6D recipe (UniPR, CVPR 2026): a dataset of LVS6D's composition, ~0.4M training stereo
# pairs and 1,000 test pairs of unseen instances at 1920 x 1200, rendered with Cycles over HDRI
# backgrounds, the objects from local copies of Google Scanned Objects and OmniObject3D, written
# as webdataset tar shards as scenes finish. docs/lvs6d.md has the commands (a Ray cluster) and
# the cost. Every key is documented in docs/configuration.md; unknown keys are an error.
#
# The three folders below are where your copies live; they must exist when the file is loaded
# (the config refuses a missing one before anything is written). Point them elsewhere with
#   --set objects.gso.dir=... --set objects.omni.dir=... --set render.hdri_dir=...
camera:                     # the LVS6D camera (the same as scenes/default.yaml)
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
  frames_per_scene: 4       # 100,000 train scenes -> 400,000 pairs; 250 test scenes -> 1,000 pairs
  table_size_m: [0.8, 1.6]
  table_aspect: [0.5, 1.0]
  placement_radius_m: 0.22
  min_gap_m: 0.005
objects:
  catalogue: combined
  sources: [gso, omni]      # obj_ids: the GSO models first, then OmniObject3D's
  gso:
    dir: /data/gso          # <model>/meshes/model.obj per model (docs/assets.md)
    unit: m
  omni:
    dir: /data/omniobject3d # raw_scans/<category>/<category>_<id>/Scan/Scan.obj
    unit: auto
  max_faces: 200000         # larger scans are decimated for rendering, texture kept
  missing_texture: untextured
render:
  renderer: blender         # Cycles (the blender extra); never the rasteriser's fallback
  gl: auto
  environment: hdri
  hdri_dir: /data/hdris     # lvs6d hdri fetch polyhaven_indoor_1k / polyhaven_outdoor_1k --out /data/hdris/...
  hdri_strength: [0.7, 1.3]
  blender:
    samples: 64
    adaptive_threshold: 0.01
    denoise: true
    device: auto            # OptiX or CUDA where a GPU is found, else the CPU
output:
  split: train              # --split test for the unseen instances
  depth_scale: 0.1
  layout: webdataset        # DIR/shards/SPLIT-*.tar as scenes finish; no loose per-pair files
  shard_size: 1000
  max_shard_bytes: 4294967296   # 4 GiB: a few hundred 1920 x 1200 pairs per shard
splits:
  unseen_fraction: 0.2      # of each category's instances, held out for --split test
  hdri_test_fraction: 0.2   # of the HDRIs, held out for --split test
  seed: 0
  subset_method: tertiles
