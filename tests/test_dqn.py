"""SafeDQN (paper §6-§7): double-Q target, Algorithm 3 masking, unsafe pairs, balanced replay."""

from __future__ import annotations

from typing import Any

import gymnasium as gym
import numpy as np
import pytest
import torch as th
from gymnasium import spaces
from torch import nn

from mixedtraffic.learning import (
    PAPER_HYPERPARAMETERS,
    BalancedReplayBuffer,
    KinematicsMLP,
    SafeDQN,
    StackedConv2D,
    VelocityMapConv3D,
)

th.set_num_threads(1)


class MaskedCorridor(gym.Env[np.ndarray, int]):
    """A 4-state toy env whose safety mask changes with the state.

    In state s only the actions in ``SAFE[s]`` are safe; every step pays 1, an episode lasts
    ``length`` steps (time limit). ``scores`` are 0.1 * action, so the highest-scoring action is 4.
    """

    SAFE = ({1}, {1, 4}, {0, 1, 2, 3, 4}, set())

    def __init__(self, length: int = 5) -> None:
        self.observation_space = spaces.Box(0.0, 1.0, (4,), np.float32)
        self.action_space = spaces.Discrete(5)
        self.length = length
        self.executed: list[tuple[int, int]] = []  # (state, action)

    def _observation(self) -> np.ndarray:
        return np.eye(4, dtype=np.float32)[self.state]

    def reset(
        self, *, seed: int | None = None, options: dict[str, Any] | None = None
    ) -> tuple[np.ndarray, dict[str, Any]]:
        super().reset(seed=seed)
        self.t = self.state = 0
        return self._observation(), {}

    def step(self, action: int) -> tuple[np.ndarray, float, bool, bool, dict[str, Any]]:
        self.executed.append((self.state, int(action)))
        self.t += 1
        self.state = self.t % 4
        return self._observation(), 1.0, False, self.t >= self.length, {}

    def action_masks(self) -> np.ndarray:
        return np.array([a in self.SAFE[self.state] for a in range(5)])

    def safety_scores(self) -> np.ndarray:
        return 0.1 * np.arange(5.0)


class ShapedCorridor(MaskedCorridor):
    """The corridor with observations of any shape (filled with state / 4)."""

    def __init__(self, shape: tuple[int, ...]) -> None:
        super().__init__()
        self.shape = shape
        self.observation_space = spaces.Box(0.0, 1.0, shape, np.float32)

    def _observation(self) -> np.ndarray:
        return np.full(self.shape, self.state / 4, np.float32)


class Table(nn.Module):
    """Q(s, ·) = one_hot(s) @ values: a Q-network whose values are set by hand."""

    def __init__(self, values: list[list[float]]) -> None:
        super().__init__()
        self.values = nn.Parameter(th.tensor(values, dtype=th.float32))

    def forward(self, observations: th.Tensor) -> th.Tensor:
        return observations @ self.values


def corridor_model(env: gym.Env[Any, Any] | None = None, **kwargs: Any) -> SafeDQN:
    settings: dict[str, Any] = {
        "prefill_episodes": 2,
        "buffer_size": 500,
        "batch_size": 8,
        "seed": 0,
    }
    settings.update(kwargs)
    return SafeDQN("MlpPolicy", env or MaskedCorridor(), **settings)


def test_defaults_follow_the_paper_table() -> None:
    default = SafeDQN("MlpPolicy", MaskedCorridor())
    assert (default.buffer_size, default.batch_size, default.gamma) == (8_000, 32, 0.95)
    assert default.learning_rate == 5e-4 and default.target_update_interval == 300
    assert (default.exploration_initial_eps, default.exploration_final_eps) == (1.0, 0.05)
    assert isinstance(default.policy.optimizer, th.optim.Adam)
    assert default.double_q and default.safety and default.prefill_episodes == 50
    assert PAPER_HYPERPARAMETERS["buffer_size"] == default.buffer_size


def test_double_q_target_matches_a_hand_computed_batch() -> None:
    model = corridor_model()
    # online w: argmax in s'=0 is action 2, in s'=1 action 0; target ŵ values differ
    model.q_net = Table([[0, 1, 5, 2, 0], [3, 0, 0, 0, 1], [0] * 5, [0] * 5])  # type: ignore[assignment]
    model.q_net_target = Table([[9, 1, 4, 2, 0], [2, 8, 0, 0, 1], [0] * 5, [0] * 5])  # type: ignore[assignment]
    next_obs = th.tensor(np.eye(4, dtype=np.float32)[[0, 1, 0]])
    rewards = th.tensor([[1.0], [-1.0], [0.5]])
    dones = th.tensor([[0.0], [0.0], [1.0]])
    gamma = 0.95
    # y = r + γ (1 - done) ŵ(s', argmax_a' w(s', a'))
    expected_double = [1.0 + gamma * 4, -1.0 + gamma * 2, 0.5]
    got = model.td_target(rewards, dones, next_obs).flatten().tolist()
    assert got == pytest.approx(expected_double)
    model.double_q = False  # plain DQN: y = r + γ (1 - done) max_a' ŵ(s', a')
    expected_plain = [1.0 + gamma * 9, -1.0 + gamma * 8, 0.5]
    assert model.td_target(rewards, dones, next_obs).flatten().tolist() == pytest.approx(
        expected_plain
    )


def test_training_executes_only_safe_actions_and_falls_back_on_the_best_score() -> None:
    env = MaskedCorridor()
    model = corridor_model(env)
    model.learn(total_timesteps=120)
    assert model._n_updates > 0
    for state, action in env.executed:
        if MaskedCorridor.SAFE[state]:
            assert action in MaskedCorridor.SAFE[state]
        else:  # no safe action: the highest safety score
            assert action == 4
    assert {a for s, a in env.executed if s == 2} == {0, 1, 2, 3, 4}  # it still explores


def test_exploration_draws_uniformly_among_the_safe_actions() -> None:
    """Algorithm 3 in training: an ε-draw is a random action; an unsafe one becomes a random safe
    one."""
    model = corridor_model()
    masks = np.tile([False, True, False, False, True], (2000, 1))  # only 1 and 4 are safe
    proposed, executed = model._choose(None, 1.0, masks, np.zeros(masks.shape))
    assert set(proposed.tolist()) == {0, 1, 2, 3, 4}
    assert set(executed.tolist()) == {1, 4}
    assert 0.4 < np.mean(executed == 1) < 0.6
    np.testing.assert_array_equal(
        executed[np.isin(proposed, [1, 4])], proposed[np.isin(proposed, [1, 4])]
    )


def test_every_intervention_stores_an_unsafe_terminal_pair() -> None:
    env = MaskedCorridor()
    model = corridor_model(env, unsafe_reward=-7.0)
    model.learn(total_timesteps=60)
    buffer = model.replay_buffer
    assert isinstance(buffer, BalancedReplayBuffer)
    n = buffer.size()
    rewards, dones = buffer.rewards[:n, 0], buffer.dones[:n, 0]
    actions = buffer.actions[:n, 0, 0].astype(int)
    states = buffer.observations[:n, 0].argmax(axis=1)
    unsafe = rewards == -7.0
    assert model.interventions_count > 0
    assert unsafe.sum() == model.interventions_count == model.unsafe_stored_count
    assert (dones[unsafe] == 1.0).all()
    for state, action in zip(states[unsafe], actions[unsafe], strict=True):
        assert action not in MaskedCorridor.SAFE[state]  # the pair holds the *unsafe* choice
    # each unsafe pair sits next to the executed transition from the same state
    executed = ~unsafe
    assert executed.sum() == 60
    assert (rewards[executed] == 1.0).all()


def test_reward_scale_scales_every_stored_reward() -> None:
    model = corridor_model(unsafe_reward=-7.0, reward_scale=0.25)
    model.learn(total_timesteps=40)
    buffer = model.replay_buffer
    assert buffer is not None
    rewards = buffer.rewards[: buffer.size(), 0]
    assert model.unsafe_stored_count > 0
    assert set(np.unique(rewards)) == {0.25, -1.75}  # the corridor's 1 and r_unsafe = -7, scaled
    assert (rewards == -1.75).sum() == model.unsafe_stored_count
    with pytest.raises(ValueError, match="reward_scale"):
        corridor_model(reward_scale=0.0)


def test_without_safety_no_pairs_and_any_action() -> None:
    env = MaskedCorridor()
    model = corridor_model(env, safety=False)
    model.learn(total_timesteps=60)
    assert model.interventions_count == 0
    assert {a for s, a in env.executed if s == 0} - {1}  # unsafe actions were executed


def test_learning_waits_for_the_prefill_episodes() -> None:
    model = corridor_model(prefill_episodes=3)
    model.learn(total_timesteps=14)  # < 3 episodes of 5 steps
    assert model._n_updates == 0 and model.completed_episodes == 2
    model.learn(total_timesteps=10, reset_num_timesteps=False)
    assert model.learning_starts == 15 and model._n_updates > 0


def test_predict_uses_the_test_rule() -> None:
    model = corridor_model()
    model.q_net = Table([[5, 1, 4, 2, 0], [0, 0, 0, 0, 1], [0] * 5, [0] * 5])  # type: ignore[assignment]
    obs = np.eye(4, dtype=np.float32)[[0, 0, 0]]
    masks = np.array([[1, 1, 1, 1, 1], [0, 1, 1, 1, 1], [0, 0, 0, 0, 0]], bool)
    scores = np.array([[9.0] * 5, [0.0, 3, 2, 1, 0], [0.1, 0.5, 0.2, 0.5, 0.0]])
    actions, _ = model.predict(obs, deterministic=True, action_masks=masks, safety_scores=scores)
    # greedy; greedy among safe (Q 4 beats the safest action 1); none safe: best score, ties by Q
    assert actions.tolist() == [0, 2, 3]
    unmasked, _ = model.predict(obs[0], deterministic=True)
    assert int(unmasked) == 0


def test_balanced_replay_draws_its_share_from_rare_events() -> None:
    space = spaces.Box(0.0, 1.0, (2,), np.float32)
    buffer = BalancedReplayBuffer(100, space, spaces.Discrete(5), device="cpu", rare_fraction=0.25)
    zero = np.zeros(2, np.float32)
    for _ in range(90):
        buffer.add_transition(zero, zero, 1, 0.0, False)
    for _ in range(2):
        buffer.add_transition(zero, zero, 1, -5.0, True, rare=True)
    sample = buffer.sample(32)
    assert sample.rewards.shape == (32, 1)
    assert (sample.rewards[-8:] == -5.0).all()  # 8 = 0.25 * 32 from the rare buffer
    assert buffer.rare_count == 2 and buffer.added_count == 92
    plain = BalancedReplayBuffer(100, space, spaces.Discrete(5), device="cpu", rare_fraction=0.0)
    plain.add_transition(zero, zero, 1, -5.0, True, rare=True)
    plain.add_transition(zero, zero, 1, 0.0, False)
    assert plain.sample(4).rewards.shape == (4, 1)


def test_rare_events_are_recognised_from_info() -> None:
    space = spaces.Box(0.0, 1.0, (2,), np.float32)
    buffer = BalancedReplayBuffer(10, space, spaces.Discrete(5), device="cpu")
    obs = np.zeros((1, 2), np.float32)
    step = (obs, obs, np.array([[1]]), np.array([0.0]))
    buffer.add(*step, np.array([True]), [{"TimeLimit.truncated": True}])  # time limit: ordinary
    buffer.add(*step, np.array([True]), [{}])  # terminated: rare
    buffer.add(*step, np.array([False]), [{"rare_event": True}])  # flagged (e.g. mission success)
    assert buffer.rare_count == 2 and buffer.size() == 3


@pytest.mark.parametrize(
    ("shape", "extractor"),
    [((11, 8), KinematicsMLP), ((5, 3, 8, 12), VelocityMapConv3D), ((5, 8, 12), StackedConv2D)],
)
def test_extractor_follows_the_observation_shape(shape: tuple[int, ...], extractor: type) -> None:
    model = corridor_model(ShapedCorridor(shape))
    assert isinstance(model.q_net.features_extractor, extractor)
    assert model.q_values(np.zeros((3, *shape), np.float32)).shape == (3, 5)


def test_float16_replay_halves_memory_and_samples_float32() -> None:
    space = spaces.Box(0.0, 1.5, (5, 2, 4, 6), np.float32)
    rng = np.random.default_rng(0)
    observations = rng.uniform(0.0, 1.5, (20, *space.shape)).astype(np.float32)
    half = BalancedReplayBuffer(
        20, space, spaces.Discrete(5), device="cpu", observation_dtype="float16"
    )
    full = BalancedReplayBuffer(20, space, spaces.Discrete(5), device="cpu")
    assert half.observations.nbytes * 2 == full.observations.nbytes
    assert half.rare.observations.dtype == np.float16
    for i in range(20):
        half.add_transition(
            observations[i], observations[(i + 1) % 20], 1, float(i), False, rare=i == 3
        )
    sample = half.sample(16)
    assert sample.observations.dtype == th.float32 and sample.next_observations.dtype == th.float32
    for obs, next_obs, reward in zip(
        sample.observations, sample.next_observations, sample.rewards, strict=True
    ):
        i = int(reward.item())  # the reward is the row's index
        assert np.allclose(obs.numpy(), observations[i], atol=1e-3)
        assert np.allclose(next_obs.numpy(), observations[(i + 1) % 20], atol=1e-3)
    with pytest.raises(ValueError, match="observation_dtype"):
        BalancedReplayBuffer(20, space, spaces.Discrete(5), device="cpu", observation_dtype="int8")


@pytest.mark.parametrize("dtype", ["float16", None])
def test_channels_last_storage_samples_the_same_batches_as_the_plain_layout(
    dtype: str | None,
) -> None:
    space = spaces.Box(0.0, 1.5, (5, 2, 4, 6), np.float32)
    rng = np.random.default_rng(1)
    observations = rng.uniform(0.0, 1.5, (30, *space.shape)).astype(np.float32)
    buffers = [
        BalancedReplayBuffer(
            25, space, spaces.Discrete(5), device="cpu", observation_dtype=dtype, channels_last=last
        )
        for last in (False, True)
    ]
    assert buffers[1].observations.shape[2:] == (2, 4, 6, 5)  # the channel axis is stored last
    for buffer in buffers:
        for i in range(30):  # wraps around the 25 rows; rows 4 and 7 are rare
            buffer.add_transition(
                observations[i],
                observations[(i + 1) % 30],
                i % 5,
                float(i),
                i % 3 == 0,
                rare=i in (4, 7),
            )
    samples = []
    for buffer in buffers:
        np.random.seed(5)  # noqa: NPY002  # SB3 samples with numpy's global generator
        samples.append(buffer.sample_stacked(16))
    (plain, plain_both), (last, last_both) = samples
    assert (
        last_both.shape == plain_both.shape == (32, *space.shape) and last_both.dtype == th.float32
    )
    assert last_both.is_contiguous(memory_format=th.channels_last_3d)
    assert th.equal(last_both, plain_both)  # a copy of the same stored numbers, no arithmetic
    for a, b in zip(plain[:5], last[:5], strict=True):
        assert th.equal(a, b)
    assert th.equal(last.observations, last_both[:16]) and th.equal(
        last.next_observations, last_both[16:]
    )
    # 0.25 * 16 rare rows
    assert (last.rewards[-4:] == 4.0).logical_or(last.rewards[-4:] == 7.0).all()
    for obs, next_obs, reward, done in zip(
        last.observations, last.next_observations, last.rewards, last.dones, strict=True
    ):
        i = int(reward.item())  # the reward is the row's index
        assert np.allclose(obs.numpy(), observations[i], atol=1e-3)
        assert np.allclose(next_obs.numpy(), observations[(i + 1) % 30], atol=1e-3)
        assert bool(done.item()) == (i % 3 == 0)
    with pytest.raises(ValueError, match="channels_last"):
        BalancedReplayBuffer(
            20, spaces.Box(0.0, 1.0, (11, 8), np.float32), spaces.Discrete(5), channels_last=True
        )


def test_stacked_samples_match_sb3s_draws() -> None:
    space = spaces.Box(0.0, 1.0, (3,), np.float32)
    buffer = BalancedReplayBuffer(50, space, spaces.Discrete(5), device="cpu", rare_fraction=0.0)
    for i in range(40):
        buffer.add_transition(
            np.full(3, i, np.float32), np.full(3, i + 1, np.float32), 0, float(i), False
        )
    np.random.seed(9)  # noqa: NPY002
    ours = buffer.sample(8)
    np.random.seed(9)  # noqa: NPY002
    sb3 = super(BalancedReplayBuffer, buffer).sample(8)
    for a, b in zip(ours[:5], sb3[:5], strict=True):
        assert th.equal(a, b)


@pytest.mark.parametrize(
    ("shape", "replay_dtype", "stored"),
    [
        ((5, 3, 8, 12), "auto", np.float16),
        ((11, 8), "auto", np.float32),
        ((5, 3, 8, 12), "float32", np.float32),
    ],
)
def test_replay_dtype_auto_stores_image_observations_in_float16(
    shape: tuple[int, ...], replay_dtype: str, stored: type
) -> None:
    model = corridor_model(ShapedCorridor(shape), replay_dtype=replay_dtype)
    assert model.replay_buffer is not None and model.replay_buffer.observations.dtype == stored
    model.learn(20)  # trains on float32 batches whatever the storage
    assert model.q_values(np.zeros((2, *shape), np.float32)).shape == (2, 5)


def test_replay_dtype_must_be_known() -> None:
    with pytest.raises(ValueError, match="replay_dtype"):
        corridor_model(replay_dtype="half")


def test_kept_partition_holds_unsafe_pairs_past_the_fifo() -> None:
    space = spaces.Box(0.0, 1.0, (2,), np.float32)
    buffer = BalancedReplayBuffer(
        10, space, spaces.Discrete(5), device="cpu", rare_fraction=0.0, kept_size=3
    )
    zero = np.zeros(2, np.float32)
    for _ in range(2):
        buffer.add_transition(zero, zero, 4, -5.0, True, kept=True)
    for _ in range(40):  # four times the FIFO's capacity: every ordinary row is overwritten
        buffer.add_transition(zero, zero, 1, 1.0, False)
    assert buffer.kept is not None and buffer.kept.size() == 2 and buffer.kept_count == 2
    sample = buffer.sample(12)  # 12 * 2 / (10 + 2) = 2 rows from the kept partition
    assert sorted(sample.rewards.flatten().tolist()) == [-5.0, -5.0] + [1.0] * 10
    assert (sample.dones.flatten()[sample.rewards.flatten() == -5.0] == 1.0).all()
    for _ in range(3):  # the partition fills at 3; the next pair goes to the FIFO and is counted
        buffer.add_transition(zero, zero, 4, -5.0, True, kept=True)
    assert buffer.kept.size() == 3 and buffer.kept_overflow == 2
    assert (buffer.rewards[:, 0] == -5.0).sum() == 2
    # kept_size 0: ordinary rows
    fifo = BalancedReplayBuffer(10, space, spaces.Discrete(5), device="cpu")
    fifo.add_transition(zero, zero, 4, -5.0, True, kept=True)
    assert fifo.kept is None and fifo.size() == 1
    with pytest.raises(ValueError, match="kept_size"):
        BalancedReplayBuffer(10, space, spaces.Discrete(5), device="cpu", kept_size=-1)


def test_unsafe_buffer_size_keeps_every_unsafe_pair() -> None:
    model = corridor_model(unsafe_reward=-7.0, unsafe_buffer_size=1_000, buffer_size=20)
    model.learn(total_timesteps=120)
    buffer = model.replay_buffer
    assert isinstance(buffer, BalancedReplayBuffer) and buffer.kept is not None
    assert model.unsafe_stored_count > 20  # more than the FIFO holds
    assert buffer.kept.size() == model.unsafe_stored_count == buffer.kept_count
    assert (buffer.kept.rewards[: buffer.kept.size(), 0] == -7.0).all()
    assert not (buffer.rewards[:, 0] == -7.0).any()  # none in the FIFO
    with pytest.raises(ValueError, match="unsafe_buffer_size"):
        corridor_model(unsafe_buffer_size=-1)


@pytest.mark.parametrize("loss", ["huber", "mse"])
def test_loss_is_the_named_one(loss: str, monkeypatch: pytest.MonkeyPatch) -> None:
    import torch.nn.functional as F

    called: list[str] = []
    for name in ("smooth_l1_loss", "mse_loss"):
        original = getattr(F, name)

        def spy(*args: Any, _name: str = name, _original: Any = original, **kwargs: Any) -> Any:
            called.append(_name)
            return _original(*args, **kwargs)

        monkeypatch.setattr(F, name, spy)
    model = corridor_model(loss=loss)
    model.learn(total_timesteps=30)
    assert model._n_updates > 0
    assert set(called) == {"mse_loss" if loss == "mse" else "smooth_l1_loss"}
    stats = model.take_train_stats()
    assert (
        stats["updates"] == model._n_updates
        and np.isfinite(stats["q_mean"])
        and stats["grad_norm"] > 0
    )
    assert model.take_train_stats()["updates"] == 0  # read once
    with pytest.raises(ValueError, match="loss"):
        corridor_model(loss="l1")


def test_mse_estimates_the_mean_of_a_bimodal_target() -> None:
    """One state, one action, a target of 100 with probability 0.3 and 0 otherwise: the squared
    error's minimiser is the mean (30); the Huber loss's (δ = 1) is near the median (0)."""
    rng = np.random.default_rng(0)
    targets = th.tensor(np.where(rng.random(4_000) < 0.3, 100.0, 0.0), dtype=th.float32)
    import torch.nn.functional as F

    fits = {}
    for name, function in (("mse", F.mse_loss), ("huber", F.smooth_l1_loss)):
        q = th.zeros(1, requires_grad=True)
        optimizer = th.optim.Adam([q], lr=0.5)
        for _ in range(1_500):
            optimizer.zero_grad()
            function(q.expand_as(targets), targets).backward()
            optimizer.step()
        fits[name] = float(q.item())
    assert abs(fits["mse"] - float(targets.mean())) < 2.0
    assert abs(fits["huber"]) < 2.0
