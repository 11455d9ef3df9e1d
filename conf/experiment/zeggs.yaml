# @package _global_
# The paper's net on ZEGGS (one folder of NNN_Style_k....{bvh,wav}, one speaker, 19 styles):
#   python -m gesture.train +experiment=zeggs data.root=/path/to/zeggs
# Deltas the data needs: the zeggs layout (val: 10% of the recordings, spread over styles), its
# skeleton (75 joints, 60 fps BVH, resampled to data.fps=30 when cached) and, as ZEGGS has no
# transcripts, sentences cut at the audio's pauses.
defaults:
  - override /data/layout: zeggs

experiment_name: zeggs

data:
  root: ${paths.data_dir}/zeggs
  cache_dir: ${paths.cache_dir}/zeggs
  missing_hint: >-
    ZEGGS is not downloadable from here: get it from https://github.com/ubisoft/ubisoft-laforge-ZeroEGGS
    (its data/ release), unpack the BVH and WAV files into one folder and pass data.root=/path/to/zeggs
  # The ZEGGS/BEAT skeleton's 64 joints without the 11 "...End" leaves (gesture/motion/joint_sets.py),
  # as GENEA_56 is the GENEA skeleton's; evaluate with `python -m gesture.evaluate
  # evaluation=zeggs_upper_body` (or zeggs_full_body).
  pose_joints: zeggs_full_body

callbacks:
  # The validation figure's joint on the ZEGGS/BEAT skeleton (GENEA's is b_r_wrist).
  free_run_figure:
    joint: RightHand
