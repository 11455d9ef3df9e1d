# @package _global_
# The demo model with a bounded look-ahead, so that it can stream (gesture.streaming, gesture.serve):
#   python -m gesture.train +experiment=demo_streaming
# Each encoder block attends to 90 frames (3 s) before a frame and 3 after it: 2 blocks look 6
# frames ahead; with the features' own look-ahead (4 frames of delta, half an FFT window) a frame is
# determined 0.376 s after the speech it depicts. The log-mel floor is per frame (top_db: null), not
# the whole recording's loudest frame minus 80 dB, which a stream cannot know in advance.
defaults:
  - demo
  - _self_

experiment_name: demo_streaming

data:
  audio:
    top_db: null

model:
  encoder:
    attention_window: [90, 3]
