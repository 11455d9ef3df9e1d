# How retargeting aligns two skeletons (gesture/motion/retarget.py, docs/character.md).
# Root translation factor; null: the ratio of the skeletons' hip heights (which also turns cm into m).
scale: null
# Bones shorter than this fraction of the figure's height (zero-length helper joints) are ignored.
min_bone_fraction: 0.0001
