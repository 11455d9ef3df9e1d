# @package data
# GENEA 2023: {trn,val,tst}/metadata.csv + {main-agent,interloctr}/{wav,bvh,tsv}/NAME_AGENT.ext
# (gesture/data/layouts/genea2023.py); data.splits names each split's folder. tst has no main-agent
# BVH, so the test split is left out of training (generate for tst/main-agent/wav instead).
layout:
  _target_: gesture.data.layouts.genea2023.Genea2023Layout
  agent: main-agent
  # Recordings whose agent has no finger motion (metadata.csv's no_finger): keep (flagged) or drop.
  no_fingers: keep
splits:
  train: trn
  val: val
