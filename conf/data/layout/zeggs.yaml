# @package data
# ZEGGS: one folder of NNN_Style_k....{bvh,wav}, no transcripts (gesture/data/layouts/zeggs.py): the
# sentences are cut at the audio's pauses (data.pauses).
# data.splits: per split a list of names, a fraction (spread over styles) or null (the rest).
layout:
  _target_: gesture.data.layouts.zeggs.ZeggsLayout
splits:
  train: null
  val: 0.1
