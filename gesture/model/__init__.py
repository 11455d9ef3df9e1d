"""The networks, as plain `nn.Module`s (no Lightning): audio encoder, pose decoder, the seq2seq net."""

from gesture.model.decoder import LSTMDecoder, LSTMState
from gesture.model.encoder import TransformerEncoder
from gesture.model.seq2seq import HybridSeq2Seq

__all__ = ["HybridSeq2Seq", "LSTMDecoder", "LSTMState", "TransformerEncoder"]
