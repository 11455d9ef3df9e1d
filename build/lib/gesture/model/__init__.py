"""The paper's net, as plain `nn.Module`s (no Lightning): audio encoder, pose decoder, the seq2seq net.

The fast one-frame decoding they run on is the engine in `gesture.decoding`.
"""

from gesture.model.decoder import LSTMDecoder
from gesture.model.encoder import TransformerEncoder
from gesture.model.seq2seq import HybridSeq2Seq

__all__ = ["HybridSeq2Seq", "LSTMDecoder", "TransformerEncoder"]
