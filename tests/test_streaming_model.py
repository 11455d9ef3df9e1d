"""The encoder's attention window: a bounded look-ahead, the same alone as in a padded batch."""

from __future__ import annotations

import pytest
import torch

from gesture.errors import InputError
from gesture.model.banded import check_attention_window, receptive_field
from gesture.model.decoder import LSTMDecoder
from gesture.model.encoder import TransformerEncoder
from gesture.model.seq2seq import HybridSeq2Seq

WINDOW = (5, 2)


def banded_net(attention_window=WINDOW) -> HybridSeq2Seq:
    torch.manual_seed(0)
    encoder = TransformerEncoder(6, 16, 2, 2, 8, 8, 32, 0.0, attention_window=attention_window)
    decoder = LSTMDecoder(9, 16, 8, 16, 1)
    return HybridSeq2Seq(encoder, decoder, encoder_window=30, encoder_overlap=8).eval()


def test_a_frame_depends_on_its_receptive_field_only():
    net = banded_net()
    audio = torch.randn(1, 100, 6)
    before, after = receptive_field(WINDOW, 2)
    frame = 50  # in the overlap of the grid windows starting at 22 and 44
    changed = audio.clone()
    changed[:, frame + after + 1 :] += 1.0
    changed[:, : frame - before] += 1.0
    same = net.encode(audio)[0, frame], net.encode(changed)[0, frame]
    assert torch.allclose(*same, atol=1e-6)
    changed[:, frame + after] += 1.0
    assert not torch.allclose(net.encode(audio)[0, frame], net.encode(changed)[0, frame], atol=1e-6)


def test_a_sequence_encodes_the_same_alone_as_padded_into_a_batch():
    net = banded_net()
    short, long = torch.randn(1, 47, 6), torch.randn(1, 100, 6)
    batch = torch.cat([torch.nn.functional.pad(short, (0, 0, 0, 53)), long])
    padding = torch.zeros(2, 100, dtype=torch.bool)
    padding[0, 47:] = True
    encoded = net.encode(batch, padding)
    assert torch.isfinite(encoded).all()
    assert torch.allclose(encoded[0, :47], net.encode(short)[0], atol=1e-5)
    assert torch.allclose(encoded[1], net.encode(long)[0], atol=1e-5)


def test_training_forward_uses_the_window():
    net = banded_net()
    audio, poses = torch.randn(1, 20, 6), torch.randn(1, 20, 9)
    padding = torch.zeros(1, 20, dtype=torch.bool)
    changed = audio.clone()
    changed[:, 15:] += 1.0  # frame 5 sees up to frame 5 + 4
    out = net(audio, poses, padding), net(changed, poses, padding)
    assert torch.allclose(out[0][:, :6], out[1][:, :6], atol=1e-6)


@pytest.mark.parametrize("window", [3, [1], [1, -1], [1.5, 2], "ab", [True, 1]])
def test_a_bad_window_is_refused_in_one_line_naming_the_setting_and_its_form(window):
    with pytest.raises(InputError, match=r"model.encoder.attention_window .*\[past, future\]") as raised:
        check_attention_window(window)
    assert "\n" not in str(raised.value)
