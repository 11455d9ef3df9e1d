"""The fast-decoding engine: the decoder run one frame at a time without gradients, fast.

`lstm_state` (the two layouts of the LSTM state), `float_step` and `int8_step` (the frame
steppers), `frame_loop` (the one per-frame loop and free-running decoding), `cuda_graphs` (that
loop recorded as CUDA graphs), `look_ahead` (the runner of training's self-fed steps) and `build`
(the decoding function `gesture.generator` calls). It reads a decoder through `float_step.StepDecoder`;
of `gesture.model` it takes only the types of what it exchanges with the net (`LSTMState`, `Decoding`).
"""

from gesture.decoding.build import DECODER_WEIGHTS, Decoding, build_decoding

__all__ = ["DECODER_WEIGHTS", "Decoding", "build_decoding"]
