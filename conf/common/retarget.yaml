# How retargeting aligns two skeletons (gesture/motion/retarget.py, docs/character.md).
# Root translation factor; null: the ratio of the skeletons' hip heights (which also turns cm into m).
scale: null
# A joint further down sets a bone's twist only when its part across the bone is at least this
# fraction of its distance (fingers set a forearm's twist; a straight chain leaves it to the parent).
twist_min_fraction: 0.05
# Bones shorter than this fraction of the figure's height (zero-length helper joints) are ignored.
min_bone_fraction: 0.0001
