# The DSI hybrid seq2seq net at paper size (GENEA 2022, section 4.1): ~24.2 M parameters.
# Encoder: Linear(40 -> 128) + sinusoidal positions, 2 post-norm blocks, 8 heads with
# d_k = d_v = 64 (inner width 512), feed-forward 1024. Decoder: previous pose Linear(672 -> 200),
# [embedding, z_t] -> 3 x LSTM(1024) -> Linear(1024 -> 672).
_target_: gesture.model.seq2seq.HybridSeq2Seq

encoder:
  _target_: gesture.model.encoder.TransformerEncoder
  audio_dim: 40
  model_dim: 128
  num_blocks: 2
  num_heads: 8
  key_dim: 64
  value_dim: 64
  feedforward_dim: 1024
  # Not given in the paper; Vaswani et al.'s value.
  dropout: 0.1

decoder:
  _target_: gesture.model.decoder.LSTMDecoder
  pose_dim: 672
  encoding_dim: ${..encoder.model_dim}
  pose_embedding_dim: 200
  hidden_size: 1024
  num_layers: 3
  # "concat" (the paper) or "add" (z_t projected to the embedding width and added).
  conditioning: concat

# The encoder sees at most 900 frames at once (the 30 s training maximum); longer inputs are
# encoded in windows overlapping by 150 frames, so every frame keeps >= 75 frames of context.
encoder_window: 900
encoder_overlap: 150
