"""The colour-matrix jitter against kornia's (torchvision's) formulas and HSV hue shift."""

import math

import pytest
import torch
from kornia.color import rgb_to_hsv
from kornia.enhance import (adjust_brightness_accumulative, adjust_contrast_with_mean_subtraction,
                            adjust_hue, adjust_saturation_with_gray_subtraction)

from memnav.models.color_jitter import LinearColorJitter, hue_rotation


def _factors(n, lo=0.9, hi=1.1, seed=0):
    g = torch.Generator().manual_seed(seed)
    return [lo + (hi - lo) * torch.rand(n, generator=g) for _ in range(3)]


def test_brightness_contrast_saturation_equal_kornia_where_nothing_clips():
    x = 0.3 + 0.4 * torch.rand(32, 3, 8, 8, generator=torch.Generator().manual_seed(1))
    b, c, s = _factors(32)
    want = adjust_saturation_with_gray_subtraction(
        adjust_contrast_with_mean_subtraction(adjust_brightness_accumulative(x, b), c), s)
    got = LinearColorJitter.apply(x, b, c, s, torch.zeros(32))
    assert torch.allclose(got, want, atol=1e-5)
    # and each factor on its own does what kornia's does (not an accident of the composition)
    one = torch.ones(32)
    assert torch.allclose(LinearColorJitter.apply(x, b, one, one, 0 * one),
                          adjust_brightness_accumulative(x, b), atol=1e-6)
    assert torch.allclose(LinearColorJitter.apply(x, one, c, one, 0 * one),
                          adjust_contrast_with_mean_subtraction(x, c), atol=1e-6)
    assert not torch.allclose(got, x, atol=1e-3)


@pytest.mark.parametrize("turns", [-0.2, -0.05, 0.05, 0.2])
def test_hue_shift_follows_kornias_hsv_shift(turns):
    # flat colour patches of mid saturation: HSV hue is defined, and nothing clips
    g = torch.Generator().manual_seed(2)
    x = (0.25 + 0.5 * torch.rand(200, 3, 1, 1, generator=g)).expand(200, 3, 2, 2).contiguous()
    one, h = torch.ones(200), torch.full((200,), turns)
    ours = LinearColorJitter.apply(x, one, one, one, h)
    theirs = adjust_hue(x, h * 2 * math.pi)

    def shift(y):  # hue change in degrees, wrapped to (-180, 180]
        d = rgb_to_hsv(y)[:, 0, 0, 0] - rgb_to_hsv(x)[:, 0, 0, 0]
        return torch.rad2deg(torch.remainder(d + math.pi, 2 * math.pi) - math.pi)

    want = turns * 360.0
    assert abs(shift(theirs).mean().item() - want) < 0.1  # kornia's shift is exact in HSV
    assert (shift(ours) - want).abs().mean().item() < 10.0  # ours: a rotation about the grey axis
    assert torch.sign(shift(ours)).eq(math.copysign(1, turns)).float().mean() > 0.9


def test_greys_stay_grey_and_hue_keeps_luma():
    grey = torch.linspace(0.1, 0.9, 16)[:, None, None, None].expand(16, 3, 4, 4).contiguous()
    b, c, s = _factors(16, 0.8, 1.2)
    h = torch.linspace(-0.5, 0.5, 16)
    out = LinearColorJitter.apply(grey, torch.ones(16), torch.ones(16), s, h)
    assert torch.allclose(out, grey, atol=1e-5)  # saturation and hue leave greys alone
    rgb = 0.2 + 0.6 * torch.rand(16, 3, generator=torch.Generator().manual_seed(3))
    rec709 = torch.tensor([0.2126, 0.7152, 0.0722])
    rotated = torch.einsum("nij,nj->ni", hue_rotation(h), rgb)
    assert torch.allclose(rotated @ rec709, rgb @ rec709, atol=2e-3)
    assert torch.allclose(hue_rotation(torch.zeros(1))[0], torch.eye(3), atol=1e-6)
    assert torch.allclose(hue_rotation(torch.ones(1))[0], torch.eye(3), atol=1e-5)  # a full turn


def test_draws_lie_in_kornias_ranges_per_image_and_reproduce():
    jit = LinearColorJitter(0.2, 0.3, 0.4, 0.1)
    torch.manual_seed(0)
    b, c, s, h = jit.draw(5000)
    for f, lo, hi in ((b, 0.8, 1.2), (c, 0.7, 1.3), (s, 0.6, 1.4), (h, -0.1, 0.1)):
        assert f.min() >= lo and f.max() <= hi
        assert f.min() < lo + 0.01 and f.max() > hi - 0.01  # spans the range
    assert abs(torch.corrcoef(torch.stack([b, c]))[0, 1].item()) < 0.05  # drawn independently
    x = torch.rand(6, 3, 8, 8)
    torch.manual_seed(4)
    a = jit(x)
    torch.manual_seed(4)
    assert torch.equal(a, jit(x)) and a.min() >= 0 and a.max() <= 1
    assert (a[0] - a[1]).abs().mean() > 0 and not torch.allclose(a, x)
    same = LinearColorJitter(0, 0, 0, 0)(x)
    assert torch.allclose(same, x, atol=1e-6)  # zero strength: the identity


def test_bad_strengths_and_shapes_are_named():
    with pytest.raises(ValueError, match="hue=0.7"):
        LinearColorJitter(hue=0.7)
    with pytest.raises(ValueError, match="contrast=-0.1"):
        LinearColorJitter(contrast=-0.1)
    with pytest.raises(ValueError, match="3 colour channels"):
        LinearColorJitter()(torch.rand(2, 4, 8, 8))
