"""Feature extractors (paper §4, §9 H3): shapes, time sensitivity of Conv3D, CPU cost."""

from __future__ import annotations

import time

import numpy as np
import pytest
import torch as th

from mixedtraffic.learning.extractors import (
    KinematicsMLP,
    StackedConv2D,
    VelocityMapConv3D,
    extractor_for,
)
from mixedtraffic.observations import KinematicsObservation
from mixedtraffic.observations.velocity_map import VelocityMap


def forward_ms(net: th.nn.Module, batch: th.Tensor, repeats: int = 20) -> float:
    with th.no_grad():
        net(batch)
        start = time.perf_counter()
        for _ in range(repeats):
            net(batch)
    return (time.perf_counter() - start) / repeats * 1e3


@pytest.mark.parametrize(
    ("extractor", "space"),
    [
        (VelocityMapConv3D, VelocityMap().space()),
        (StackedConv2D, VelocityMap().space()),
        (KinematicsMLP, KinematicsObservation().space()),
    ],
)
def test_four_agents_forward_to_128_features(extractor: type, space) -> None:
    """Shape of a 4-agent forward pass (its time is printed; budgets belong in benchmarks)."""
    th.set_num_threads(1)
    net = extractor(space)
    batch = th.as_tensor(np.stack([space.sample() for _ in range(4)]))
    features = net(batch)
    assert features.shape == (4, 128)
    assert th.isfinite(features).all()
    print(
        f"{extractor.__name__}: {forward_ms(net, batch):.2f} ms for 4 agents, input {space.shape}"
    )


def test_conv3d_sees_the_order_of_frames() -> None:
    space = VelocityMap(ahead=20, behind=10, lateral=6, history=3).space()
    net = VelocityMapConv3D(space)
    stack = th.as_tensor(space.sample()[None])
    reversed_time = stack.flip(2)
    assert not th.allclose(net(stack), net(reversed_time))


def test_extractor_for_picks_by_shape_and_rejects_unknown_names() -> None:
    assert extractor_for(VelocityMap().space()) is VelocityMapConv3D
    assert extractor_for(VelocityMap().space(), "conv2d") is StackedConv2D
    assert extractor_for(KinematicsObservation().space()) is KinematicsMLP
    with pytest.raises(ValueError, match="extractor='resnet'"):
        extractor_for(KinematicsObservation().space(), "resnet")
    with pytest.raises(ValueError, match="4-D Box"):
        VelocityMapConv3D(KinematicsObservation().space())


@pytest.mark.parametrize("extractor", [VelocityMapConv3D, StackedConv2D])
def test_channel_widths_are_configurable_and_checked(extractor: type) -> None:
    space = VelocityMap(ahead=20, behind=10, lateral=6, history=3).space()
    net = extractor(space, channels=[4, 6])
    assert (net.convolutions[0].out_channels, net.convolutions[2].out_channels) == (4, 6)
    assert net(th.as_tensor(space.sample()[None])).shape == (1, 128)
    for bad in ((0, 4), (4,), (4.0, 6), "16,32"):
        with pytest.raises(ValueError, match="channels="):
            extractor(space, channels=bad)


@pytest.mark.parametrize(
    ("shape", "size", "reference"),
    [
        ((3, 32, 1, 4, 11), (1, 4, 8), th.nn.AdaptiveAvgPool3d),
        ((2, 4, 3, 7, 22), (1, 4, 8), th.nn.AdaptiveAvgPool3d),
        ((3, 32, 4, 11), (4, 8), th.nn.AdaptiveAvgPool2d),
        ((2, 5, 9, 5), (4, 8), th.nn.AdaptiveAvgPool2d),  # growing an axis repeats values
    ],
)
def test_average_pool_matches_adaptive_pooling_values_and_gradients(
    shape: tuple[int, ...], size: tuple[int, ...], reference: type
) -> None:
    from mixedtraffic.learning.extractors import AveragePool

    x = th.rand(*shape, generator=th.Generator().manual_seed(0), requires_grad=True)
    weights = th.rand(*shape[:-len(size)], *size, generator=th.Generator().manual_seed(1))
    ours, theirs = AveragePool(size)(x), reference(size)(x)
    assert ours.shape == theirs.shape
    th.testing.assert_close(ours, theirs, rtol=1e-6, atol=1e-6)
    (gradient,) = th.autograd.grad((ours * weights).sum(), x)
    (expected,) = th.autograd.grad((theirs * weights).sum(), x)
    th.testing.assert_close(gradient, expected, rtol=1e-6, atol=1e-6)
    channels_last = x.detach().contiguous(
        memory_format=th.channels_last_3d if x.dim() == 5 else th.channels_last
    )
    th.testing.assert_close(AveragePool(size)(channels_last), theirs.detach(), rtol=1e-6, atol=1e-6)
