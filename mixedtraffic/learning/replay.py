"""Balanced experience replay, paper §6 ("the buffer is re-balanced to compensate for skewed data").

Crashes and mission successes are rare: in a buffer of 8,000 ordinary steps a few dozen of them
would be drawn about once per hundred batches. :class:`BalancedReplayBuffer` therefore keeps a
copy of every *rare* transition in a small buffer of its own and draws a fixed share of each
batch from it::

    batch = (1 - f) · B transitions from the main buffer  +  f · B from the rare buffer

with f = ``rare_fraction`` (when the rare buffer is still empty, the whole batch comes from the
main buffer). A transition is rare when its ``info["rare_event"]`` is True (set by
:class:`~mixedtraffic.views.training.TrainingView`: the agent crashed, or the mission
was accomplished, in that step); without that key, when it ended the episode by termination
rather than by the time limit.

The buffer stores every transition on its own row (it keeps one column whatever the number of
envs), so that the learner can add single transitions: the unsafe pairs of paper §7 and the
partners' experience of semi-sequential training (:meth:`add_transition`).

With ``kept_size > 0`` the unsafe pairs (``add_transition(..., kept=True)``) go to a third
buffer that is never overwritten (paper §7: the labels of unsafe actions are never dropped).
Its rows are drawn as if they stood in the main buffer: of the ``(1 - f) · B`` main draws, a
share ``kept / (main + kept)`` comes from it. Once it is full, further unsafe pairs go to the
main buffer (and age out there); ``kept_overflow`` counts them.
"""

from __future__ import annotations

from typing import Any

import numpy as np
import torch as th
from gymnasium import spaces
from stable_baselines3.common.buffers import ReplayBuffer
from stable_baselines3.common.type_aliases import ReplayBufferSamples
from stable_baselines3.common.vec_env import VecNormalize

__all__ = ["BalancedReplayBuffer", "is_rare_event"]


def is_rare_event(info: dict[str, Any], done: bool) -> bool:
    """Whether a transition goes to the rare buffer too.

    :param info: the step's info dict
    :param done: whether the step ended the episode
    """
    if "rare_event" in info:
        return bool(info["rare_event"])
    return bool(done) and not info.get("TimeLimit.truncated", False)


class BalancedReplayBuffer(ReplayBuffer):
    """SB3 replay buffer plus a small buffer of rare transitions mixed into every batch.

    :param buffer_size: capacity of the main buffer [transitions]
    :param observation_space: one agent's observation space
    :param action_space: the action space (Discrete)
    :param device: torch device of the sampled tensors
    :param n_envs: number of envs feeding the buffer (rows are stored one by one regardless)
    :param optimize_memory_usage: not supported (single transitions break its layout)
    :param handle_timeout_termination: bootstrap through time-limit ends (SB3's convention)
    :param rare_size: capacity of the rare buffer [transitions]
    :param kept_size: capacity of the never-overwritten buffer of unsafe pairs [transitions];
        0: unsafe pairs are ordinary rows of the main buffer (and age out)
    :param rare_fraction: share f of each batch drawn from the rare buffer, in [0, 1); 0 turns
        balancing off
    :param observation_dtype: dtype the observations are stored in ("float16" halves the memory
        of VelocityMap histories: 8,000 transitions of the default (5, 4, 28, 90) take 1.6 GB
        instead of 3.2 GB); sampled batches are always float32. None: the observation space's dtype
    :param channels_last: store each observation with its first (channel) axis last, for image
        observations of 3 or more dimensions. Sampled batches keep the observation space's shape,
        as a view in torch's channels-last memory format, which the convolutions of the
        VelocityMap extractors run on about 1.6 times faster (same values)
    """

    channels_last = False  # the defaults of buffers pickled before these options existed
    kept: ReplayBuffer | None = None
    kept_count = 0
    kept_overflow = 0

    def __init__(
        self,
        buffer_size: int,
        observation_space: spaces.Space[Any],
        action_space: spaces.Space[Any],
        device: th.device | str = "auto",
        n_envs: int = 1,
        optimize_memory_usage: bool = False,
        handle_timeout_termination: bool = True,
        rare_size: int = 1000,
        rare_fraction: float = 0.25,
        observation_dtype: str | None = None,
        channels_last: bool = False,
        kept_size: int = 0,
    ) -> None:
        if optimize_memory_usage:
            raise ValueError("optimize_memory_usage=True is not supported by BalancedReplayBuffer")
        if not 0.0 <= rare_fraction < 1.0:
            raise ValueError(f"rare_fraction={rare_fraction!r} must lie in [0, 1)")
        if isinstance(rare_size, bool) or not isinstance(rare_size, int) or rare_size < 1:
            raise ValueError(f"rare_size={rare_size!r} must be an integer >= 1")
        if isinstance(kept_size, bool) or not isinstance(kept_size, int) or kept_size < 0:
            raise ValueError(f"kept_size={kept_size!r} must be an integer >= 0")
        self.observation_dtype = observation_dtype
        if observation_dtype is not None:
            if not isinstance(observation_space, spaces.Box):
                raise ValueError(
                    f"observation_dtype={observation_dtype!r} needs a Box observation space"
                )
            if observation_dtype not in ("float16", "float32"):
                raise ValueError(
                    f"observation_dtype={observation_dtype!r} must be 'float16', 'float32' or None"
                )
            observation_space = spaces.Box(
                observation_space.low.astype(observation_dtype),
                observation_space.high.astype(observation_dtype),
                dtype=np.dtype(observation_dtype).type,
            )
        if not isinstance(channels_last, bool):
            raise ValueError(f"channels_last={channels_last!r} must be a bool")
        if channels_last:
            if not isinstance(observation_space, spaces.Box) or len(observation_space.shape) < 3:
                raise ValueError(
                    "channels_last=True needs a Box observation space of 3 or more dimensions; "
                    f"got {observation_space!r}"
                )
            observation_space = spaces.Box(
                np.moveaxis(observation_space.low, 0, -1),
                np.moveaxis(observation_space.high, 0, -1),
                dtype=observation_space.dtype.type,
            )
        self.channels_last = channels_last
        super().__init__(
            buffer_size,
            observation_space,
            action_space,
            device=device,
            n_envs=1,
            handle_timeout_termination=handle_timeout_termination,
        )
        self.source_envs = n_envs
        self.rare_fraction = float(rare_fraction)
        self.rare = ReplayBuffer(
            rare_size,
            observation_space,
            action_space,
            device=device,
            n_envs=1,
            handle_timeout_termination=handle_timeout_termination,
        )
        if kept_size > 0:
            self.kept = ReplayBuffer(
                kept_size,
                observation_space,
                action_space,
                device=device,
                n_envs=1,
                handle_timeout_termination=handle_timeout_termination,
            )
        self.added_count = 0  # transitions added to the main buffer
        self.rare_count = 0  # of which also added to the rare buffer
        self.kept_count = 0  # transitions added to the kept buffer
        self.kept_overflow = 0  # kept transitions that found it full and went to the main buffer

    def add(
        self,
        obs: np.ndarray,
        next_obs: np.ndarray,
        action: np.ndarray,
        reward: np.ndarray,
        done: np.ndarray,
        infos: list[dict[str, Any]],
    ) -> None:
        """Add one transition per env (SB3's interface), routing rare ones to both buffers."""
        obs, next_obs = np.asarray(obs), np.asarray(next_obs)
        action, reward, done = np.asarray(action), np.asarray(reward), np.asarray(done)
        for i, info in enumerate(infos):
            self.add_transition(
                obs[i],
                next_obs[i],
                int(action.reshape(len(infos), -1)[i, 0]),
                float(reward.reshape(-1)[i]),
                bool(done.reshape(-1)[i]),
                timeout=bool(info.get("TimeLimit.truncated", False)),
                rare=is_rare_event(info, bool(done.reshape(-1)[i])),
            )

    def add_transition(
        self,
        observation: np.ndarray,
        next_observation: np.ndarray,
        action: int,
        reward: float,
        done: bool,
        *,
        timeout: bool = False,
        rare: bool = False,
        kept: bool = False,
    ) -> None:
        """Add a single transition ``(s, a, r, s', done)``.

        :param observation: s, one agent's observation
        :param next_observation: s' (ignored by the target when ``done``)
        :param action: a, the meta-action
        :param reward: r
        :param done: whether s' is terminal (no bootstrapping)
        :param timeout: whether the episode ended by its time limit (then it bootstraps)
        :param rare: also store it in the rare buffer
        :param kept: store it in the never-overwritten buffer instead of the main one (when the
            buffer has one and it is not full)
        """
        observation, next_observation = self._stored(observation), self._stored(next_observation)
        args = (
            observation[None],
            next_observation[None],
            np.array([[action]]),
            np.array([reward], dtype=np.float32),
            np.array([done], dtype=np.float32),
            [{"TimeLimit.truncated": timeout}],
        )
        if kept and self.kept is not None and not self.kept.full:
            self.kept.add(*args)
            self.kept_count += 1  # SB3 sets `full` when the last row is written
            return
        if kept and self.kept is not None:
            self.kept_overflow += 1
        ReplayBuffer.add(self, *args)
        self.added_count += 1
        if rare:
            self.rare.add(*args)
            self.rare_count += 1

    def _stored(self, observation: np.ndarray) -> np.ndarray:
        """``observation`` in the stored layout (channels last or not) and dtype.

        torch does the transpose and the cast in one pass, several times faster than numpy's
        float16 conversion, which would otherwise run on assignment into the buffer.
        """
        array = np.asarray(observation)
        stored = self.observations.dtype
        if array.dtype == stored and not self.channels_last:
            return array
        if array.dtype.kind != "f" or stored.kind != "f":
            return np.moveaxis(array, 0, -1) if self.channels_last else array
        tensor = th.from_numpy(np.ascontiguousarray(array))
        if self.channels_last:
            tensor = tensor.movedim(0, -1)
        out = np.empty(tensor.shape, dtype=stored)
        th.from_numpy(out).copy_(tensor)
        return out

    def sample(self, batch_size: int, env: VecNormalize | None = None) -> ReplayBufferSamples:
        """A batch of ``batch_size``: a share ``rare_fraction`` from the rare buffer, if any."""
        return self.sample_stacked(batch_size, env=env)[0]

    def sample_stacked(
        self, batch_size: int, env: VecNormalize | None = None
    ) -> tuple[ReplayBufferSamples, th.Tensor]:
        """A batch as :meth:`sample`, plus its observations and next observations in one tensor.

        The second value is ``(2 · batch_size, ...)`` float32: the batch's s, then its s'. The
        samples' ``observations`` and ``next_observations`` are views of its two halves, so a
        double-Q step can run the online network on s and s' in one forward pass without
        concatenating them. The rows are gathered straight from the stored arrays into one
        buffer and converted to float32 once. The random draws are SB3's (a row, then an env
        column, per buffer), so a seeded run samples the same transitions as SB3's ``sample``.
        """
        rare_count = round(self.rare_fraction * batch_size) if self.rare.size() > 0 else 0
        kept_rows = self.kept.size() if self.kept is not None else 0
        kept_count = (
            round((batch_size - rare_count) * kept_rows / (kept_rows + self.size()))
            if kept_rows
            else 0
        )
        main_count = batch_size - rare_count - kept_count
        if env is not None:  # normalised observations: SB3's own path
            main = super().sample(main_count, env=env)
            for buffer, count in ((self.rare, rare_count), (self.kept, kept_count)):
                if buffer is not None and count > 0:
                    extra = buffer.sample(count, env=env)
                    main = ReplayBufferSamples(
                        *(th.cat([a, b]) for a, b in zip(main[:5], extra[:5], strict=True))
                    )
            both = th.cat((main.observations, main.next_observations)).float()
        else:
            sources: list[tuple[ReplayBuffer, np.ndarray]] = [(self, _draw_rows(self, main_count))]
            if rare_count > 0:
                sources.append((self.rare, _draw_rows(self.rare, rare_count)))
            if kept_count > 0 and self.kept is not None:
                sources.append((self.kept, _draw_rows(self.kept, kept_count)))
            stacked = np.empty((2 * batch_size, *self.obs_shape), dtype=self.observations.dtype)
            start = 0
            for buffer, rows in sources:
                end = start + rows.size
                np.take(
                    buffer.observations[:, 0], rows, axis=0, out=stacked[start:end], mode="clip"
                )
                np.take(
                    buffer.next_observations[:, 0],
                    rows,
                    axis=0,
                    out=stacked[batch_size + start : batch_size + end],
                    mode="clip",
                )
                start = end

            def column(name: str) -> th.Tensor:
                parts = []
                for buffer, rows in sources:
                    if name == "dones":  # only the dones that are not time-limit ends
                        parts.append(buffer.dones[rows, 0] * (1 - buffer.timeouts[rows, 0]))
                    else:
                        parts.append(getattr(buffer, name)[rows, 0])
                values = np.concatenate(parts)
                return self.to_torch(values if name == "actions" else values.reshape(-1, 1))

            both = th.from_numpy(stacked).to(self.device, th.float32)
            main = ReplayBufferSamples(
                both[:batch_size],
                column("actions"),
                both[batch_size:],
                column("dones"),
                column("rewards"),
            )
        if self.channels_last:  # (2B, ..., C) -> (2B, C, ...), a view
            both = both.movedim(-1, 1)
        main = main._replace(observations=both[:batch_size], next_observations=both[batch_size:])
        return main, both


def _draw_rows(buffer: ReplayBuffer, count: int) -> np.ndarray:
    """``count`` random rows of a one-column SB3 buffer, with SB3's two draws (row, then env)."""
    upper = buffer.buffer_size if buffer.full else buffer.pos
    rows = np.random.randint(0, upper, size=count)  # noqa: NPY002  (SB3 draws from numpy's global generator)
    np.random.randint(0, high=buffer.n_envs, size=(count,))  # noqa: NPY002  (SB3's env column: always 0 here)
    return rows
