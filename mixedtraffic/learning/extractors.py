"""Feature extractors of the Q-network, paper §4 and §9 (H3, architectures).

Each is an SB3 :class:`~stable_baselines3.common.torch_layers.BaseFeaturesExtractor`; SB3's
Q-network puts a small MLP head on the features (``net_arch``) and outputs the five Q-values.

- :class:`VelocityMapConv3D`, the paper's architecture: a VelocityMap history of shape
  ``(C, T, H, W)`` read by 3D convolutions, which convolve over time as well as space, so the
  first layer already sees motion between consecutive frames::

      Conv3d(C → 16, kernel (2, 4, 4), stride (1, 4, 4)) → ReLU      4 x 4 px patches, frame pairs
      Conv3d(16 → 32, kernel (T-1, 3, 3), stride (1, 2, 2)) → ReLU    time folded away
      average pool to (1, 4, 8) → flatten → Linear(1024 → 128) → ReLU

- :class:`StackedConv2D`, the "Conv2D + DQN" baseline: the same input with time stacked into
  the channels, ``(C · T, H, W)``, read by 2D convolutions (motion only appears after mixing
  all frames in the first layer).
- :class:`KinematicsMLP`: the kinematic vector (``(vehicles + 1, features)``) flattened into a
  two-layer MLP.

A 4-D Box is not an image space to SB3 (it only knows ``(C, H, W)`` uint8 images), so the
extractor must be given explicitly: :func:`extractor_for` picks one from the observation shape.
All three stay small enough that a CPU forward pass for 4 agents takes about 1 ms
(``tests/test_extractors.py`` prints the times).
"""

from __future__ import annotations

from typing import Any

import numpy as np
import torch as th
from gymnasium import spaces
from stable_baselines3.common.torch_layers import BaseFeaturesExtractor
from torch import nn

__all__ = [
    "EXTRACTORS",
    "AveragePool",
    "KinematicsMLP",
    "StackedConv2D",
    "VelocityMapConv3D",
    "extractor_for",
]


def _box_shape(observation_space: spaces.Space[Any], ndim: int, name: str) -> tuple[int, ...]:
    if not isinstance(observation_space, spaces.Box) or len(observation_space.shape) != ndim:
        raise ValueError(
            f"{name} needs a {ndim}-D Box observation space; got {observation_space!r}"
        )
    return tuple(int(s) for s in observation_space.shape)


def _channel_pair(channels: Any) -> tuple[int, int]:
    """``channels`` as two positive ints, or a ValueError naming the parameter."""
    values = tuple(channels) if isinstance(channels, list | tuple) else ()
    if len(values) != 2 or not all(
        isinstance(c, int) and not isinstance(c, bool) and c >= 1 for c in values
    ):
        raise ValueError(f"channels={channels!r} must be two positive integers, e.g. (16, 32)")
    return values[0], values[1]


class AveragePool(nn.Module):
    """``nn.AdaptiveAvgPool{2,3}d(output_size)`` as a product with fixed averaging matrices.

    Adaptive pooling averages, along each spatial axis of size n, the windows
    ``[floor(i n / m), ceil((i + 1) n / m))`` for the m outputs i. That is a linear map of the
    axis, a fixed (n, m) matrix, so the pool is a matrix product per axis whose size changes (an
    axis that keeps its size is left alone). On a CPU the product and its gradient take about a
    tenth of the time of PyTorch's adaptive kernels; the values agree with them to float32
    rounding (the windows of 3 are summed as thirds). The matrices are built on the first input
    of each shape; the module has no parameters or state, so checkpoints are unchanged.

    :param output_size: the output's spatial size, one entry per axis
    """

    def __init__(self, output_size: tuple[int, ...]) -> None:
        super().__init__()
        self.output_size = tuple(int(m) for m in output_size)
        self._matrices: dict[tuple[int, int, th.dtype, th.device], th.Tensor] = {}

    def _matrix(self, n: int, m: int, like: th.Tensor) -> th.Tensor:
        key = (n, m, like.dtype, like.device)
        if key not in self._matrices:
            matrix = th.zeros(n, m, dtype=like.dtype, device=like.device)
            for i in range(m):
                start, end = (i * n) // m, -(-((i + 1) * n) // m)
                matrix[start:end, i] = 1.0 / (end - start)
            self._matrices[key] = matrix
        return self._matrices[key]

    def forward(self, x: th.Tensor) -> th.Tensor:
        axes = len(self.output_size)
        x = x.contiguous()
        for offset, m in enumerate(self.output_size):
            axis = x.dim() - axes + offset
            n = x.shape[axis]
            if n != m:
                x = (x.movedim(axis, -1) @ self._matrix(n, m, x)).movedim(-1, axis)
        return x

    def extra_repr(self) -> str:
        return f"output_size={self.output_size}"


class KinematicsMLP(BaseFeaturesExtractor):
    """Flatten the kinematic vector, then ``Linear → ReLU → Linear → ReLU``.

    :param observation_space: a Box of any shape (flattened)
    :param features_dim: output features
    :param hidden: hidden layer width
    """

    def __init__(
        self, observation_space: spaces.Space[Any], features_dim: int = 128, hidden: int = 128
    ) -> None:
        super().__init__(observation_space, features_dim)
        size = int(np.prod(observation_space.shape or (1,)))
        self.net = nn.Sequential(
            nn.Flatten(),
            nn.Linear(size, hidden),
            nn.ReLU(),
            nn.Linear(hidden, features_dim),
            nn.ReLU(),
        )

    def forward(self, observations: th.Tensor) -> th.Tensor:
        out: th.Tensor = self.net(observations)
        return out


class VelocityMapConv3D(BaseFeaturesExtractor):
    """3D convolutions over a VelocityMap history ``(C, T, H, W)`` (paper §4).

    :param observation_space: a 4-D Box ``(C, T, H, W)``
    :param features_dim: output features
    :param channels: output channels of the two convolutions
    """

    def __init__(
        self,
        observation_space: spaces.Space[Any],
        features_dim: int = 128,
        channels: tuple[int, int] = (16, 32),
    ) -> None:
        super().__init__(observation_space, features_dim)
        channels = _channel_pair(channels)
        c, t, h, w = _box_shape(observation_space, 4, "VelocityMapConv3D")
        patch = (min(4, h), min(4, w))  # 4 x 4 px, or less on a tiny map
        first_t = min(2, t)
        second_t = max(1, t - first_t + 1)  # what is left of time after the first layer
        self.convolutions = nn.Sequential(
            nn.Conv3d(c, channels[0], kernel_size=(first_t, *patch), stride=(1, *patch)),
            nn.ReLU(),
            nn.Conv3d(
                channels[0],
                channels[1],
                kernel_size=(second_t, 3, 3),
                stride=(1, 2, 2),
                padding=(0, 1, 1),
            ),
            nn.ReLU(),
            AveragePool((1, 4, 8)),
            nn.Flatten(),
        )
        self.head = nn.Sequential(nn.Linear(channels[1] * 32, features_dim), nn.ReLU())

    def forward(self, observations: th.Tensor) -> th.Tensor:
        out: th.Tensor = self.head(self.convolutions(observations))
        return out


class StackedConv2D(BaseFeaturesExtractor):
    """2D convolutions over the frames stacked as channels ``(C · T, H, W)``: the baseline.

    :param observation_space: a 4-D Box ``(C, T, H, W)`` or a 3-D Box ``(C, H, W)``
    :param features_dim: output features
    :param channels: output channels of the two convolutions
    """

    def __init__(
        self,
        observation_space: spaces.Space[Any],
        features_dim: int = 128,
        channels: tuple[int, int] = (16, 32),
    ) -> None:
        super().__init__(observation_space, features_dim)
        channels = _channel_pair(channels)
        shape = observation_space.shape or ()
        if not isinstance(observation_space, spaces.Box) or len(shape) not in (3, 4):
            raise ValueError(f"StackedConv2D needs a 3-D or 4-D Box; got {observation_space!r}")
        stacked = int(np.prod(shape[:-2]))
        patch = (min(4, int(shape[-2])), min(4, int(shape[-1])))
        self.convolutions = nn.Sequential(
            nn.Conv2d(stacked, channels[0], kernel_size=patch, stride=patch),
            nn.ReLU(),
            nn.Conv2d(channels[0], channels[1], kernel_size=3, stride=2, padding=1),
            nn.ReLU(),
            AveragePool((4, 8)),
            nn.Flatten(),
        )
        self.head = nn.Sequential(nn.Linear(channels[1] * 32, features_dim), nn.ReLU())

    def forward(self, observations: th.Tensor) -> th.Tensor:
        frames = observations.flatten(1, -3)  # (B, C·T, H, W)
        out: th.Tensor = self.head(self.convolutions(frames))
        return out


EXTRACTORS: dict[str, type[BaseFeaturesExtractor]] = {
    "mlp": KinematicsMLP,
    "conv3d": VelocityMapConv3D,
    "conv2d": StackedConv2D,
}


def extractor_for(
    observation_space: spaces.Space[Any], kind: str = "auto"
) -> type[BaseFeaturesExtractor]:
    """The extractor class for an observation space.

    :param observation_space: one agent's observation space
    :param kind: "auto" (4-D → conv3d, 3-D → conv2d, otherwise mlp), or one of :data:`EXTRACTORS`
    """
    if kind != "auto":
        if kind not in EXTRACTORS:
            raise ValueError(
                f"extractor={kind!r} is unknown; choose 'auto' or one of {sorted(EXTRACTORS)}"
            )
        return EXTRACTORS[kind]
    ndim = len(observation_space.shape or ())
    return VelocityMapConv3D if ndim == 4 else StackedConv2D if ndim == 3 else KinematicsMLP
