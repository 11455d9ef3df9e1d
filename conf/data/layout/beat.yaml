# @package data
# BEAT v0.2.x: SPEAKER_ID/NAME.{bvh,wav,TextGrid}, NAME = ID_NAME_TYPE_START_END
# (gesture/data/layouts/beat.py). data.splits: per split a list of names, a fraction (spread over
# speakers) or null (the rest): gesture/data/layouts/splits.py.
layout:
  _target_: gesture.data.layouts.beat.BeatLayout
  types: [0, 1]   # English speech and conversation
splits:
  train: null
  val: 0.1
