# @package _global_
# The paper's system (+experiment=genea22) with the bounded look-ahead of +experiment=demo_streaming,
# so that it can stream:
#   python -m gesture.train +experiment=genea22_streaming data.root=/path/to/genea2022
defaults:
  - genea22
  - _self_

experiment_name: genea22_streaming

data:
  audio:
    top_db: null

model:
  encoder:
    attention_window: [90, 3]
