import numpy as np
import pytest
import torch

from memnav.lit.reach_data import sample_pairs
from memnav.models.augment import PanoramaAugment
from memnav.models.encoder import PanoramaEncoder, ResNet18, SmallCNN
from memnav.models.reachability import ReachabilityNet


def _pano(b=2, v=4, h=64, w=64, seed=0):
    g = torch.Generator().manual_seed(seed)
    return torch.randint(0, 256, (b, v, h, w, 3), dtype=torch.uint8, generator=g)


@pytest.mark.parametrize("backbone", ["resnet18", "small"])
@pytest.mark.parametrize("norm", ["group", "batch"])
def test_encoder_shapes(backbone, norm):
    x = _pano()
    for agg, shape in [("sum", (2, None)), ("cat+fc", (2, 128)), ("none", (2, 4, None))]:
        enc = PanoramaEncoder(backbone, norm, agg, views=4, out_dim=128 if agg == "cat+fc" else None)
        out = enc(x)
        d = enc.backbone.out_dim
        assert out.shape == tuple(d if s is None else s for s in shape)
    assert isinstance(PanoramaEncoder("resnet18").backbone, ResNet18)
    assert PanoramaEncoder("resnet18").out_dim == 512
    assert isinstance(PanoramaEncoder("small").backbone, SmallCNN)


@pytest.mark.parametrize("backbone", ["resnet18", "small"])
def test_channels_last_equals_nchw(backbone):
    """The channels-last convolutions give NCHW's features and gradients up to rounding."""
    torch.manual_seed(0)
    enc = PanoramaEncoder(backbone, "group", "none")
    x = _pano(v=4, h=32, w=32)
    out = {}
    for layout in (True, False):
        enc.backbone.channels_last = layout
        enc.zero_grad()
        f = enc(x)
        f.square().sum().backward()
        out[layout] = f.detach(), [q.grad.clone() for q in enc.parameters()]
    (fa, ga), (fb, gb) = out[True], out[False]
    assert torch.allclose(fa, fb, rtol=1e-4, atol=1e-5)
    for a, b in zip(ga, gb):
        assert torch.allclose(a, b, rtol=1e-3, atol=1e-5 * b.abs().max().item())


def test_sum_aggregation_is_rotation_invariant():
    enc = PanoramaEncoder("small", "group", "sum").eval()
    x = _pano()
    with torch.no_grad():
        a, b = enc(x), enc(torch.roll(x, 1, dims=1))
        c = PanoramaEncoder("small", "group", "cat+fc").eval()
        assert torch.allclose(a, b, atol=1e-4)
        assert not torch.allclose(c(x), c(torch.roll(x, 1, dims=1)), atol=1e-4)


def test_bad_options_are_named():
    with pytest.raises(ValueError, match="backbone"):
        PanoramaEncoder("vgg")
    with pytest.raises(ValueError, match="norm"):
        PanoramaEncoder("small", "layer")


def _float(b=3, v=4, h=48, w=48):
    torch.manual_seed(0)
    base = torch.rand(1, 1, 3, h, w)
    return base.expand(b, v, 3, h, w).contiguous()  # every view and sample identical


def test_augmentation_is_independent_per_view_and_sample():
    aug = PanoramaAugment()
    torch.manual_seed(1)
    out = aug(_float())
    views = out.flatten(2)
    for s in range(3):
        for i in range(4):
            for j in range(i + 1, 4):
                assert (views[s, i] - views[s, j]).abs().mean() > 1e-3, (s, i, j)
    assert (views[0, 0] - views[1, 0]).abs().mean() > 1e-3


def test_augmentation_reproducible_identity_and_range():
    x = _float()
    torch.manual_seed(5)
    a = PanoramaAugment()(x)
    torch.manual_seed(5)
    b = PanoramaAugment()(x)
    assert torch.equal(a, b)
    assert a.min() >= 0 and a.max() <= 1 and a.shape == x.shape
    off = PanoramaAugment(enabled=False)
    assert off(x) is x
    u8 = _pano(h=32, w=32)
    out = PanoramaAugment()(u8)
    assert out.dtype == torch.uint8 and out.shape == u8.shape


def test_reachability_compare_matches_forward():
    net = ReachabilityNet("small", "group").eval()
    x = _pano(b=5)
    with torch.no_grad():
        e = net.embed(x)
        probs = net.compare(e[0], e)
        direct = torch.sigmoid(net(x[:1].expand_as(x), x))
        assert probs.shape == (5,) and torch.allclose(probs, direct, atol=1e-5)
        batched = net.compare(e[:2], e.unsqueeze(0).expand(2, 5, -1))
        assert batched.shape == (2, 5) and torch.allclose(batched[0], probs, atol=1e-6)


def test_pair_labels():
    rng = np.random.default_rng(0)
    rows = sample_pairs(500, 300, k=10, negative_gap=50, rng=rng)
    gap = np.abs(rows[:, 0] - rows[:, 1])
    pos, neg = rows[:, 2] == 1, rows[:, 2] == 0
    assert pos.sum() == neg.sum() == 300
    assert (gap[pos] >= 1).all() and (gap[pos] <= 10).all()
    assert (gap[neg] > 50).all()
    assert (rows[:, :2] >= 0).all() and (rows[:, :2] < 500).all()
    assert 0.3 < (rows[:, 0] > rows[:, 1]).mean() < 0.7  # order swapped at random
    with pytest.raises(ValueError, match="too short"):
        sample_pairs(40, 10, 10, 50, rng)
