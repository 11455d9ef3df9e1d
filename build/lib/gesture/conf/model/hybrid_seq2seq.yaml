# The DSI hybrid seq2seq net (paper section 4.1) inside its LightningModule.
# Encoder: Linear(40 -> 128) + sinusoidal positions, 2 post-norm blocks, 8 heads of width 64, FF 1024.
# Decoder: previous pose Linear(672 -> 200), [embedding, z_t] -> 3 x LSTM(1024) -> Linear(1024 -> 672).
# The widths of the data (40, 672) follow data.audio.n_mfcc and data.pose_joints.
_target_: gesture.training.module.GestureModule

# The net's class; the module builds it from encoder, decoder, encoder_window, encoder_overlap and
# preroll_frames below (kept at the top of `model`, where sweeps set e.g. model.decoder.hidden_size).
net:
  _target_: gesture.model.seq2seq.HybridSeq2Seq
  _partial_: true

encoder:
  _target_: gesture.model.encoder.TransformerEncoder
  audio_dim: ${gesture.audio_width:${data.audio.n_mfcc}}
  model_dim: 128
  num_blocks: 2
  num_heads: 8
  key_dim: 64
  value_dim: 64
  feedforward_dim: 1024
  dropout: 0.1
  # [past, future]: each frame attends to this many frames before and after it, in every block
  # (the look-ahead is num_blocks x future frames; +experiment=demo_streaming). null: the whole
  # input (the paper); such a net cannot stream.
  attention_window: null

decoder:
  _target_: gesture.model.decoder.LSTMDecoder
  pose_dim: ${gesture.pose_width:${data.pose_joints}}
  encoding_dim: ${model.encoder.model_dim}
  pose_embedding_dim: 200
  hidden_size: 1024
  num_layers: 3
  conditioning: concat

# The window follows the longest training sentence (data.segmentation.max_duration_s x data.fps);
# longer inputs are encoded in windows of that many frames, overlapping by encoder_overlap.
encoder_window: ${gesture.frames:${data.segmentation.max_duration_s},${data.fps}}
encoder_overlap: 150
# Free-running decoding (generation, streaming, validation) first steps this many frames on the
# first frame's encoding and drops their poses, so that the decoder's zero state has settled when
# frame 0 is decoded. 0: start from the zero state (checkpoints written before this key).
preroll_frames: 30

optimizer:
  _target_: torch.optim.Adam
  _partial_: true
  lr: 1.0e-3
# A partial torch LR scheduler (stepped once per epoch; monitor val/loss), null: constant rate.
scheduler: null

# On CUDA, the curriculum's runs of self-fed frames replay CUDA graphs (no per-frame launch cost).
# If a capture or replay fails, they step without graphs (one warning; same results, slower).
cuda_graph_look_ahead: true
# At most this many such graphs (one per batch size and run length; about 2 x max_self_fed in a
# curriculum run); other shapes step without graphs.
cuda_graph_cache: 32
# How float32 products compute on a GPU, for the fused LSTM and the frame stepper alike (so that
# training, the curriculum's look-ahead and inference agree): ieee (full float32) or tf32
# (TensorFloat-32 on Ampere and later: faster, about 1e-3 relative). No effect on CPU.
float32_precision: ieee
