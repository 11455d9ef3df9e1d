# @package _global_
# The paper's net on BEAT v0.2.x English (speaker folders of NAME.{bvh,wav,TextGrid}):
#   python -m gesture.train +experiment=beat data.root=/path/to/beat_english
# Deltas the data needs: the beat layout (val: 10% of the recordings, spread over speakers; pass
# data.splits.val=[NAME,...] for a list), the TextGrid tier `words`, and BEAT's skeleton (75 joints,
# 120 fps BVH, resampled to data.fps=30 when cached).
defaults:
  - override /data/layout: beat

experiment_name: beat

data:
  root: ${paths.data_dir}/beat
  cache_dir: ${paths.cache_dir}/beat
  missing_hint: >-
    BEAT is not downloadable from here: get BEAT v0.2.1 (https://pantomatrix.github.io/BEAT/), unpack
    its English speakers' folders and pass data.root=/path/to/beat (the folder holding 1/ 2/ ...)
  word_tier: words
  # The ZEGGS/BEAT skeleton's 64 joints without the 11 "...End" leaves (gesture/motion/joint_sets.py),
  # as GENEA_56 is the GENEA skeleton's; evaluate with `python -m gesture.evaluate
  # evaluation=zeggs_upper_body` (or zeggs_full_body).
  pose_joints: zeggs_full_body

callbacks:
  # The validation figure's joint on the ZEGGS/BEAT skeleton (GENEA's is b_r_wrist).
  free_run_figure:
    joint: RightHand
