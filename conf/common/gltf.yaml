# The glTF binary (.glb) export (gesture/character/gltf.py, docs/character.md). glTF is in metres,
# +Y up: positions are scaled by metres_per_unit; null detects it: 0.01 (cm) when the rest pose is
# taller than metres_height_limit file units, else 1 (m).
metres_per_unit: null
metres_height_limit: 3.0
# The figure: a box around each bone, box_width_fraction of its length wide, within these widths.
box_width_fraction: 0.3
box_min_width_m: 0.01
box_max_width_m: 0.08
# A joint whose translation never leaves its rest OFFSET by more than this gets no translation channel.
still_tolerance_m: 1.0e-6
# The file's asset.generator.
generator: gesture
