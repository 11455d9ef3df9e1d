# @package _global_
# The paper's net on the GENEA Challenge 2023 data (the main agent of each dyadic recording):
#   python -m gesture.train +experiment=genea23 data.root=/path/to/genea2023
# Only the layout differs from genea22: the same Talking-With-Hands skeleton at 30 fps, GENEA tsv
# transcripts. Recordings without finger motion are kept, flagged (data.layout.no_fingers=drop leaves
# them out). tst/ has no main-agent BVH: generate for tst/main-agent/wav after training.
defaults:
  - override /data/layout: genea2023

experiment_name: genea23

data:
  root: ${paths.data_dir}/genea2023
  cache_dir: ${paths.cache_dir}/genea2023
  missing_hint: >-
    The GENEA Challenge 2023 dataset is not downloadable from here: request it from the GENEA
    organisers (https://genea-workshop.github.io/2023/challenge/), unpack it and pass
    data.root=/path/to/genea2023 (the folder with trn/ val/ tst/ and their metadata.csv)
