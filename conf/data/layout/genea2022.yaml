# @package data
# GENEA 2022: {trn,val,tst}/{wav,bvh,tsv}/NAME.ext (gesture/data/layouts/genea2022.py);
# data.splits names each split's folder.
layout:
  _target_: gesture.data.layouts.genea2022.Genea2022Layout
splits:
  train: trn
  val: val
  test: tst
