# @package data
# Any folder of NAME.wav + NAME.bvh, a transcript optional beside (NAME.tsv, NAME.TextGrid,
# NAME.json) (gesture/data/layouts/folder.py). data.splits: per split a list of names
# (data.splits.val=[a,b]), a fraction or null (the rest): gesture/data/layouts/splits.py.
layout:
  _target_: gesture.data.layouts.folder.FolderLayout
splits:
  train: null
  val: 0.2
