"""The bunch network's encoders: each variant takes its ImageNet weights and gives the four
feature maps the decoder expects."""

from __future__ import annotations

import pytest

from vendemmia.errors import InputError

torch = pytest.importorskip("torch")

from vendemmia.perception.learned.network import (  # noqa: E402
    ENCODERS,
    OUTPUT_STRIDE,
    BunchNet,
    load_pretrained_encoder,
)
from vendemmia.perception.learned.train import ENCODER_VARIANTS, TrainConfig  # noqa: E402


@pytest.mark.parametrize("variant", sorted(ENCODERS))
def test_each_encoder_takes_every_pretrained_tensor_and_gives_four_strides(variant):
    net = BunchNet(encoder=variant)
    copied = load_pretrained_encoder(net)
    assert copied == len(net.encoder.state_dict())
    net.eval()
    with torch.no_grad():
        feats = net.encoder(torch.zeros(1, 3, 128, 160))
        out = net(torch.zeros(1, 3, 128, 160))
    assert [f.shape[1] for f in feats] == list(net.encoder.channels)
    assert [(f.shape[2], f.shape[3]) for f in feats] == [(128 // s, 160 // s)
                                                        for s in (4, 8, 16, 32)]
    assert out.shape == (1, 7, 128 // OUTPUT_STRIDE, 160 // OUTPUT_STRIDE)


def test_the_frozen_blocks_end_at_stride_four():
    for variant in ENCODERS:
        net = BunchNet(encoder=variant)
        net.freeze_stem()
        enc = net.encoder
        frozen = [not any(p.requires_grad for p in b.parameters()) for b in enc._blocks]
        assert frozen == [i <= enc.taps[0] for i in range(len(enc._blocks))]


def test_the_training_offers_the_networks_encoders_and_refuses_others():
    assert set(ENCODER_VARIANTS) == set(ENCODERS)
    with pytest.raises(InputError, match="encoder"):
        BunchNet(encoder="lite9")
    with pytest.raises(InputError, match="encoder"):
        TrainConfig(encoder="resnet")
