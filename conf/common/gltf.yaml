# The glTF binary (.glb) export (gesture/character/gltf.py, docs/character.md). glTF is in metres,
# +Y up: positions are scaled by metres_per_unit; null detects it: the first of `units` (name: metres
# per unit, in order of preference) under which the rest pose's height lies within
# plausible_height_m, else the one that comes nearest that range (by ratio).
metres_per_unit: null
units:
  m: 1.0
  cm: 0.01
  mm: 0.001
  inch: 0.0254
plausible_height_m: [0.8, 2.5]
# A warning when the exported figure (rest pose) is taller than this, in metres.
tall_warning_m: 3.0
# The figure: a box around each bone, box_width_fraction of its length wide, within these widths.
box_width_fraction: 0.3
box_min_width_m: 0.01
box_max_width_m: 0.08
# A joint whose translation never leaves its rest OFFSET by more than this gets no translation channel.
still_tolerance_m: 1.0e-6
# A frame time within this fraction of 1/round(fps) is taken as that (a BVH's 0.0333333 as 1/30), so
# that keyframes land on whole frames (Blender: 239, not 238.9997).
frame_time_tolerance: 1.0e-4
# The file's asset.generator.
generator: gesture
