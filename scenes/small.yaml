# A quick preset for tests and previews: small images, few objects and frames.
camera:
  width_px: 320
  height_px: 200
  fx_px: 239.5325
  fy_px: 239.5325
  cx_px: 158.8543
  cy_px: 98.312
  baseline_m: 0.13
scene:
  objects_min: 3
  objects_max: 6
  frames_per_scene: 2
objects:
  instances_per_category: 3
render:
  # The rasteriser, also when bpy is installed (where "auto" would pick Cycles, minutes per
  # pair): the tests and previews that use this preset exercise the pipeline, not the backend.
  # --renderer blender (or --set render.renderer=blender) still overrides it.
  renderer: pyrender
