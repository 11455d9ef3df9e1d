# @package _global_
# The DSI system of the GENEA Challenge 2022 (Saleh, ICMI '22), with the paper's hyperparameters:
#   python -m gesture.train +experiment=genea22 data.root=/path/to/genea2022
defaults:
  - override /data: genea22
  - override /model: hybrid_seq2seq

experiment_name: genea22

data:
  fps: 30
  audio:
    n_mfcc: 20            # MFCC 20 + delta 20 = 40 per frame
  segmentation:
    max_gap_s: 0.5        # a longer pause starts a new sentence
    max_duration_s: 30.0  # sentences under 30 s (900 frames)
  pose_joints: null       # GENEA_56: 56 joints x 12 = 672

model:
  encoder:
    audio_dim: 40
    model_dim: 128
    num_blocks: 2
    num_heads: 8
    key_dim: 64
    value_dim: 64
    feedforward_dim: 1024
  decoder:
    pose_dim: 672
    pose_embedding_dim: 200
    hidden_size: 1024
    num_layers: 3
    conditioning: concat
  optimizer:
    lr: 1.0e-3

# Dance Revolution curriculum: p = floor(epoch * 0.01) self-fed frames, then 10 teacher-forced.
callbacks:
  curriculum:
    teacher_frames: 10
    rate: 0.01
    max_self_fed: 10

trainer:
  max_epochs: 500
