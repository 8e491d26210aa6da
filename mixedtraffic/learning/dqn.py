"""SafeDQN: double DQN with the safety prioritizer, paper §6 (Algorithm 1) and §7 (Algorithm 3).

A subclass of stable-baselines3's :class:`~stable_baselines3.DQN` that keeps SB3's collection
loop and changes only its extension points:

- ``train``: the **double-Q target** (paper §6)::

      y = r + γ (1 - done) Q(s', argmax_a' Q(s', a'; w); ŵ)

  with w the online network and ŵ the target network (copied every ``target_update_interval``
  steps). ``double_q=False`` gives the plain DQN target ``r + γ (1 - done) max_a' Q(s', a'; ŵ)``.
  The loss is the Huber loss between Q(s, a; w) and y.
- ``_sample_action`` (warm-up and ε-greedy exploration) applies **Algorithm 3's training rule**.
  The policy proposes a_t: with probability ε a uniformly random action, otherwise the greedy
  one (always random during warm-up). If the mask says a_t is unsafe, the executed action is
  drawn the same way among the safe actions only (random among the safe ones, or the safe one
  with the highest Q); with no safe action, the one with the highest safety score.
- ``_store_transition`` stores the executed transition as usual and, for every mask
  intervention, the **unsafe pair** ``(s_t, a_t, r_unsafe, done=True)``, whose DDQN target is
  just r_unsafe (paper §7). Unsafe pairs are never dropped.
- ``predict`` applies **Algorithm 3's test rule** when given the masks: the safe action with the
  highest Q (never "the safest action" while a safe greedy one exists).

The replay buffer is a :class:`~mixedtraffic.learning.replay.BalancedReplayBuffer` (rare events
mixed into each batch at ``rare_fraction``), and learning waits until ``prefill_episodes``
episodes are in the buffer. The masks come from the env's ``action_masks()`` (a
:class:`~mixedtraffic.views.LearnerView` forwards the learner's row); if the env also has
``safety_scores()`` (a :class:`~mixedtraffic.views.training.TrainingView`) they are
used for the all-unsafe fallback.

Defaults follow the paper's table: buffer 8,000, batch 32, learning rate 5e-4 (Adam),
Target_update 300, γ = 0.95, ε 1.0 → 0.05 linear.
"""

from __future__ import annotations

import copy
from collections.abc import Callable
from typing import Any

import numpy as np
import torch as th
from gymnasium import spaces
from stable_baselines3 import DQN
from stable_baselines3.common.buffers import ReplayBuffer
from stable_baselines3.common.type_aliases import GymEnv, Schedule
from torch.nn import functional as F

from mixedtraffic.learning.extractors import extractor_for
from mixedtraffic.learning.replay import BalancedReplayBuffer
from mixedtraffic.safety.selection import select_action

__all__ = ["PAPER_HYPERPARAMETERS", "SafeDQN"]

_NOT_YET = 2**62  # learning_starts until the buffer holds prefill_episodes episodes

PAPER_HYPERPARAMETERS: dict[str, Any] = {
    "buffer_size": 8_000,  # [transitions]
    "batch_size": 32,
    "learning_rate": 5e-4,  # Adam
    "target_update_interval": 300,  # [env steps]
    "gamma": 0.95,
    "exploration_initial_eps": 1.0,
    "exploration_final_eps": 0.05,
}


_TRAIN_STATS = ("updates", "loss", "q_mean", "grad_norm")
"""What ``SafeDQN.train_stats`` sums over gradient steps: their number, then the per-step values."""


def _storage_dtype(replay_dtype: str, space: Any) -> str | None:
    """The replay buffer's observation dtype for ``replay_dtype`` (see :class:`SafeDQN`)."""
    if replay_dtype != "auto":
        return replay_dtype
    if isinstance(space, spaces.Box) and len(space.shape) >= 3 and space.dtype == np.float32:
        return "float16"
    return None


_FUSED_ADAM = tuple(int(p) for p in th.__version__.split(".")[:2]) >= (2, 4)  # fused Adam on CPU


def observation_config_of(env: Any) -> dict[str, Any] | None:
    """The env's ``observation`` config, found through views and wrappers (their ``env``), or
    None."""
    for _ in range(16):
        config = getattr(env, "config", None)
        if isinstance(config, dict) and isinstance(config.get("observation"), dict):
            return copy.deepcopy(config["observation"])
        env = getattr(env, "env", None)
        if env is None:
            break
    return None


class SafeDQN(DQN):
    """Double DQN with safety-masked exploration and unsafe-transition replay.

    :param policy: SB3 policy ("MlpPolicy" works for every observation: the extractor is chosen
        from the observation shape unless ``policy_kwargs`` names one)
    :param env: a single-agent env, usually a LearnerView or TrainingView
    :param learning_rate: Adam step size
    :param buffer_size: replay capacity [transitions]
    :param batch_size: transitions per gradient step
    :param gamma: discount γ
    :param target_update_interval: env steps between target-network copies ŵ ← w
    :param exploration_initial_eps: ε at the start
    :param exploration_final_eps: ε at the end of the decay
    :param exploration_fraction: share of the training budget over which ε decays linearly
    :param train_freq: env steps between gradient steps
    :param gradient_steps: gradient steps each time
    :param double_q: use the double-Q target (paper §6); False: the plain max target
    :param safety: mask actions with the env's ``action_masks()`` (paper §7)
    :param unsafe_reward: r_unsafe stored with each unsafe pair (default: the ego crash weight)
    :param reward_scale: factor applied to every stored reward (r_unsafe included). It leaves the
        optimal policy unchanged but keeps the TD errors of a large, sparse reward (such as the
        social sum's mission bonus) in the Huber loss's quadratic range
    :param loss: "huber" (SB3's smooth L1 with δ = 1, the paper's DQN) or "mse". Past δ the Huber
        loss is linear, so Q estimates the median of a bimodal target (an ordinary step against a
        rare mission bonus); the squared error estimates its mean
    :param unsafe_buffer_size: capacity [transitions] of a replay partition that is never
        overwritten, holding the unsafe pairs (paper §7); 0: they are ordinary rows of the FIFO
        buffer and age out with it
    :param balanced_replay: mix rare events into each batch
    :param rare_fraction: share of each batch drawn from the rare buffer
    :param rare_buffer_size: capacity of the rare buffer [transitions]
    :param prefill_episodes: episodes collected (masked random actions) before learning starts
    :param replay_dtype: dtype of the stored observations: "float16", "float32", or "auto"
        (float16 for image-like observations such as VelocityMap histories, which halves the
        buffer's memory; the observation space's own dtype otherwise)
    :param share_experience: store the partners' ``info["partner_transitions"]`` too
    :param extractor: "auto", "mlp", "conv3d" or "conv2d" when ``policy_kwargs`` has none
    :param extractor_kwargs: keyword arguments of that extractor (e.g. ``{"channels": (16, 32)}``)
    :param net_arch: hidden layers of the Q head on top of the features
    :param kwargs: any other argument of SB3's DQN (seed, device, verbose, ...)

    ``observation_config`` is the env's ``observation`` config the network reads (taken from
    ``env``, saved with the model): the evaluators and panels build their envs with it, so that a
    VelocityMap network is never given kinematics rows.
    """

    def __init__(
        self,
        policy: str | type[Any] = "MlpPolicy",
        env: GymEnv | str | None = None,
        learning_rate: float | Schedule = PAPER_HYPERPARAMETERS["learning_rate"],
        buffer_size: int = PAPER_HYPERPARAMETERS["buffer_size"],
        batch_size: int = PAPER_HYPERPARAMETERS["batch_size"],
        gamma: float = PAPER_HYPERPARAMETERS["gamma"],
        target_update_interval: int = PAPER_HYPERPARAMETERS["target_update_interval"],
        exploration_initial_eps: float = PAPER_HYPERPARAMETERS["exploration_initial_eps"],
        exploration_final_eps: float = PAPER_HYPERPARAMETERS["exploration_final_eps"],
        exploration_fraction: float = 0.5,
        train_freq: int | tuple[int, str] = 1,
        gradient_steps: int = 1,
        *,
        double_q: bool = True,
        safety: bool = True,
        unsafe_reward: float = -5.0,
        reward_scale: float = 1.0,
        loss: str = "huber",
        unsafe_buffer_size: int = 0,
        balanced_replay: bool = True,
        rare_fraction: float = 0.25,
        rare_buffer_size: int = 1_000,
        prefill_episodes: int = 50,
        replay_dtype: str = "auto",
        share_experience: bool = False,
        extractor: str = "auto",
        extractor_kwargs: dict[str, Any] | None = None,
        net_arch: list[int] | None = None,
        policy_kwargs: dict[str, Any] | None = None,
        device: th.device | str = "cpu",
        _init_setup_model: bool = True,
        **kwargs: Any,
    ) -> None:
        if (
            isinstance(prefill_episodes, bool)
            or not isinstance(prefill_episodes, int)
            or prefill_episodes < 0
        ):
            raise ValueError(f"prefill_episodes={prefill_episodes!r} must be an integer >= 0")
        if "learning_starts" in kwargs:
            raise ValueError(
                "learning_starts is set by prefill_episodes; pass prefill_episodes instead"
            )
        if (
            isinstance(reward_scale, bool)
            or not isinstance(reward_scale, int | float)
            or not reward_scale > 0
        ):
            raise ValueError(f"reward_scale={reward_scale!r} must be a number > 0")
        if loss not in ("huber", "mse"):
            raise ValueError(f"loss={loss!r} must be 'huber' or 'mse'")
        if (
            isinstance(unsafe_buffer_size, bool)
            or not isinstance(unsafe_buffer_size, int)
            or unsafe_buffer_size < 0
        ):
            raise ValueError(f"unsafe_buffer_size={unsafe_buffer_size!r} must be an integer >= 0")
        if replay_dtype not in ("auto", "float16", "float32"):
            raise ValueError(
                f"replay_dtype={replay_dtype!r} must be 'auto', 'float16' or 'float32'"
            )
        super().__init__(
            policy,
            env,  # type: ignore[arg-type]
            learning_rate=learning_rate,
            buffer_size=buffer_size,
            batch_size=batch_size,
            gamma=gamma,
            target_update_interval=target_update_interval,
            exploration_initial_eps=exploration_initial_eps,
            exploration_final_eps=exploration_final_eps,
            exploration_fraction=exploration_fraction,
            train_freq=train_freq,
            gradient_steps=gradient_steps,
            learning_starts=_NOT_YET if prefill_episodes > 0 else 0,
            replay_buffer_class=BalancedReplayBuffer,
            replay_buffer_kwargs={
                "rare_size": rare_buffer_size,
                "rare_fraction": rare_fraction if balanced_replay else 0.0,
                "kept_size": unsafe_buffer_size,
            },
            policy_kwargs=dict(policy_kwargs or {}),
            device=device,
            _init_setup_model=False,
            **kwargs,
        )
        self.double_q = double_q
        self.safety = safety
        self.unsafe_reward = float(unsafe_reward)
        self.reward_scale = float(reward_scale)
        self.loss = loss
        self.unsafe_buffer_size = unsafe_buffer_size
        self.prefill_episodes = prefill_episodes
        self.share_experience = share_experience
        self.replay_dtype = replay_dtype
        self.extractor = extractor
        self.extractor_kwargs = dict(extractor_kwargs or {})
        self.net_arch = list(net_arch) if net_arch is not None else [64]
        self.episode_budget: int | None = None  # total episodes, if the budget is in episodes:
        # then ε decays over episodes, not over steps
        self.interventions_count = 0  # mask interventions on the learner
        self.unsafe_stored_count = 0  # unsafe pairs stored (learner and partners)
        self.completed_episodes = 0
        self._rng = np.random.default_rng(kwargs.get("seed"))
        self._pending_unsafe: list[tuple[int, int]] = []
        # sums over gradient steps since the last read (see `take_train_stats`)
        self.train_stats: dict[str, float] = dict.fromkeys(_TRAIN_STATS, 0.0)
        # called at clean episode boundaries
        self.episode_end_hook: Callable[[], None] | None = None
        # called when an episode is counted
        self.episode_counted_hook: Callable[[], None] | None = None
        self._at_episode_boundary = False
        self.observation_config: dict[str, Any] | None = observation_config_of(env)
        if _init_setup_model:
            self._setup_model()

    # ------------------------------------------------------------------ model

    def _setup_model(self) -> None:
        kwargs = self.policy_kwargs
        if "features_extractor_class" not in kwargs:
            kwargs["features_extractor_class"] = extractor_for(
                self.observation_space, self.extractor
            )
            if self.extractor_kwargs:
                kwargs.setdefault("features_extractor_kwargs", dict(self.extractor_kwargs))
        kwargs.setdefault("net_arch", self.net_arch)
        kwargs.setdefault("optimizer_class", th.optim.Adam)
        self.replay_buffer_kwargs.setdefault(
            "observation_dtype", _storage_dtype(self.replay_dtype, self.observation_space)
        )
        space = self.observation_space
        self.replay_buffer_kwargs.setdefault(
            "channels_last", isinstance(space, spaces.Box) and len(space.shape) == 4
        )
        if kwargs["optimizer_class"] is th.optim.Adam and _FUSED_ADAM:
            # one fused kernel instead of a loop over the 16 parameter tensors: about 20 % less
            # time per gradient step on a CPU (same update rule)
            kwargs["optimizer_kwargs"] = {"fused": True, **kwargs.get("optimizer_kwargs", {})}
        super()._setup_model()

    def q_values(self, observations: np.ndarray) -> np.ndarray:
        """Q(s, ·; w) for a batch of observations, (B, 5)."""
        tensor, _ = self.policy.obs_to_tensor(observations)
        with th.no_grad():
            return self.q_net(tensor).cpu().numpy()

    def td_target(
        self,
        rewards: th.Tensor,
        dones: th.Tensor,
        next_observations: th.Tensor,
        next_online: th.Tensor | None = None,
    ) -> th.Tensor:
        """The regression target y of a batch, (B, 1) (double-Q when ``double_q``).

        :param rewards: (B, 1) rewards r
        :param dones: (B, 1) 1.0 where s' is terminal
        :param next_observations: (B, ...) next observations s'
        :param next_online: (B, 5) Q(s', ·; w) if already computed (double-Q's argmax)
        """
        with th.no_grad():
            target_values = self.q_net_target(next_observations)
            if self.double_q:
                if next_online is None:
                    next_online = self.q_net(next_observations)
                best = next_online.argmax(dim=1, keepdim=True)
                next_values = target_values.gather(1, best)
            else:
                next_values = target_values.max(dim=1, keepdim=True).values
            return rewards + (1.0 - dones) * self.gamma * next_values

    def train(self, gradient_steps: int, batch_size: int = 32) -> None:
        """Gradient steps on Huber or squared error (``loss``) of Q(s, a; w) against y from
        :meth:`td_target`; logs the loss, the mean Q of the batch and the gradient norm before
        clipping."""
        self.policy.set_training_mode(True)
        self._update_learning_rate(self.policy.optimizer)
        buffer = self.replay_buffer
        if not isinstance(buffer, BalancedReplayBuffer):
            raise TypeError(f"SafeDQN needs a BalancedReplayBuffer; got {type(buffer).__name__}")
        losses, q_means, norms = [], [], []
        loss_function = F.mse_loss if self.loss == "mse" else F.smooth_l1_loss
        for _ in range(gradient_steps):
            batch, stacked = buffer.sample_stacked(batch_size, env=self._vec_normalize_env)
            if self.double_q:  # one forward pass of w over s and s' (stacked: s, then s')
                both = self.q_net(stacked)
                q_values, next_online = both[:batch_size], both[batch_size:].detach()
            else:
                q_values, next_online = self.q_net(batch.observations), None
            target = self.td_target(
                batch.rewards, batch.dones, batch.next_observations, next_online
            )
            predicted = q_values.gather(1, batch.actions.long())
            loss = loss_function(predicted, target)
            self.policy.optimizer.zero_grad()
            loss.backward()
            norm = th.nn.utils.clip_grad_norm_(self.policy.parameters(), self.max_grad_norm)
            self.policy.optimizer.step()
            losses.append(loss.item())
            q_means.append(predicted.detach().mean().item())
            norms.append(float(norm))
        self._n_updates += gradient_steps
        self.logger.record("train/n_updates", self._n_updates, exclude="tensorboard")
        self.logger.record("train/loss", float(np.mean(losses)))
        self.logger.record("train/q_mean", float(np.mean(q_means)))
        self.logger.record("train/grad_norm", float(np.mean(norms)))
        stats = self.train_stats
        stats["updates"] += gradient_steps
        stats["loss"] += float(np.sum(losses))
        stats["q_mean"] += float(np.sum(q_means))
        stats["grad_norm"] += float(np.sum(norms))

    # ------------------------------------------------------------------ acting (Algorithm 3)

    def _env_safety(self, count: int) -> tuple[np.ndarray, np.ndarray]:
        """(n_envs, 5) masks and scores [s] of the training envs (all safe without a mask)."""
        actions = int(self.action_space.n)  # type: ignore[attr-defined]
        env = self.env
        if not self.safety or env is None or not env.has_attr("action_masks"):
            return np.ones((count, actions), bool), np.full((count, actions), np.inf)
        masks = np.stack(env.env_method("action_masks")).astype(bool)
        if env.has_attr("safety_scores"):
            scores = np.stack(env.env_method("safety_scores")).astype(float)
        else:
            scores = masks.astype(float)
        return masks, scores

    def _choose(
        self,
        observations: np.ndarray | None,
        epsilon: float,
        masks: np.ndarray,
        scores: np.ndarray,
    ) -> tuple[np.ndarray, np.ndarray]:
        """Algorithm 3 with one exploration draw: (proposed, executed) actions, each (B,).

        ``observations=None`` means warm-up (no Q-values needed, every draw explores).
        """
        count = masks.shape[0]
        explore: np.ndarray = np.asarray(self._rng.random(count) < epsilon)
        noise = self._rng.random(masks.shape)
        if observations is None or explore.all():
            preference = noise
        else:
            preference = np.where(explore[:, None], noise, self.q_values(observations))
        proposed = preference.argmax(axis=1)
        # the proposal ranks first in `preference`, so a safe proposal is kept; an unsafe one
        # becomes the best safe action by the same preference (random or greedy)
        executed = np.asarray(select_action(preference, masks, scores))
        return proposed, executed

    def _sample_action(
        self, learning_starts: int, action_noise: Any = None, n_envs: int = 1
    ) -> tuple[np.ndarray, np.ndarray]:
        warm_up = self.num_timesteps < learning_starts
        masks, scores = self._env_safety(n_envs)
        observations = None if warm_up else np.asarray(self._last_obs)
        proposed, executed = self._choose(
            observations,
            1.0 if warm_up else self.exploration_rate,
            masks,
            scores,
        )
        self._pending_unsafe = [
            (int(i), int(proposed[i])) for i in np.flatnonzero(proposed != executed)
        ]
        self.interventions_count += len(self._pending_unsafe)
        return executed, executed

    def predict(
        self,
        observation: np.ndarray | dict[str, np.ndarray],
        state: tuple[np.ndarray, ...] | None = None,
        episode_start: np.ndarray | None = None,
        deterministic: bool = False,
        action_masks: np.ndarray | None = None,
        safety_scores: np.ndarray | None = None,
    ) -> tuple[np.ndarray, tuple[np.ndarray, ...] | None]:
        """Actions for one observation or a batch.

        With ``action_masks`` (True = safe, one row per observation) the test rule of
        Algorithm 3 applies: the safe action with the highest Q, or with no safe action the one
        with the highest ``safety_scores`` [s] (ties and missing scores: the highest Q). Without
        masks it is plain greedy. ``deterministic=False`` explores with the current ε.
        """
        obs = np.asarray(observation)
        vectorized = self.policy.is_vectorized_observation(obs)
        batch = obs if vectorized else obs[None]
        actions = int(self.action_space.n)  # type: ignore[attr-defined]
        masks = (
            np.ones((batch.shape[0], actions), bool)
            if action_masks is None
            else np.asarray(action_masks, bool).reshape(batch.shape[0], actions)
        )
        scores = (
            masks.astype(float)
            if safety_scores is None
            else np.asarray(safety_scores, float).reshape(masks.shape)
        )
        epsilon = 0.0 if deterministic else self.exploration_rate
        _, executed = self._choose(batch, epsilon, masks, scores)
        return (executed if vectorized else executed[0]), state

    # ------------------------------------------------------------------ replay

    def _store_transition(
        self,
        replay_buffer: ReplayBuffer,
        buffer_action: np.ndarray,
        new_obs: np.ndarray | dict[str, np.ndarray],
        reward: np.ndarray,
        dones: np.ndarray,
        infos: list[dict[str, Any]],
    ) -> None:
        observations = self._last_obs
        scale = self.reward_scale
        super()._store_transition(
            replay_buffer, buffer_action, new_obs, reward * scale, dones, infos
        )
        if not isinstance(replay_buffer, BalancedReplayBuffer):
            raise TypeError(
                f"SafeDQN needs a BalancedReplayBuffer; got {type(replay_buffer).__name__}"
            )
        assert isinstance(observations, np.ndarray)
        for env_index, unsafe_action in self._pending_unsafe:
            self._store_unsafe(replay_buffer, observations[env_index], unsafe_action)
        self._pending_unsafe = []
        if self.share_experience:
            for info in infos:
                for step in info.get("partner_transitions", ()):
                    replay_buffer.add_transition(
                        step.observation,
                        step.next_observation,
                        step.action,
                        step.reward * scale,
                        step.terminated,
                        rare=step.rare,
                    )
                    if step.unsafe_action is not None:
                        self._store_unsafe(replay_buffer, step.observation, step.unsafe_action)
        finished = int(np.sum(dones))
        self._count_episodes(finished)
        self._at_episode_boundary = finished > 0  # the last step stored ended an episode
        if finished and self.episode_counted_hook is not None:
            self.episode_counted_hook()

    def collect_rollouts(self, *args: Any, **kwargs: Any) -> Any:
        """SB3's collection, after calling :attr:`episode_end_hook` when the last collection ended
        on an episode's last step.

        That is the one clean boundary: the finished episode is stored and counted, SB3's step
        bookkeeping (target updates, ε) and the gradient steps that followed the collection are
        done, and nothing of the next collection has run (the env is reset, not stepped). A
        checkpoint taken there resumes exactly as the uninterrupted run goes on.
        """
        if self._at_episode_boundary and self.episode_end_hook is not None:
            self._at_episode_boundary = False
            self.episode_end_hook()
        return super().collect_rollouts(*args, **kwargs)

    def _store_unsafe(
        self, buffer: BalancedReplayBuffer, observation: np.ndarray, action: int
    ) -> None:
        """Store ``(s, a_unsafe, r_unsafe, done=True)`` (paper §7)."""
        buffer.add_transition(
            observation,
            observation,
            action,
            self.unsafe_reward * self.reward_scale,
            True,
            kept=True,
        )
        self.unsafe_stored_count += 1

    def take_train_stats(self) -> dict[str, float]:
        """Mean loss, mean Q of the sampled actions and mean gradient norm (before clipping) over
        the gradient steps since the last call (NaN when there were none), and their number;
        resets the sums."""
        stats, self.train_stats = self.train_stats, dict.fromkeys(_TRAIN_STATS, 0.0)
        count = stats["updates"]
        means = {key: (stats[key] / count if count else float("nan")) for key in _TRAIN_STATS[1:]}
        return {"updates": count, **means}

    def _count_episodes(self, finished: int) -> None:
        """Count finished episodes; learning starts once ``prefill_episodes`` are in."""
        self.completed_episodes += finished
        if self.learning_starts == _NOT_YET and self.completed_episodes >= self.prefill_episodes:
            self.learning_starts = self.num_timesteps

    def _update_current_progress_remaining(self, num_timesteps: int, total_timesteps: int) -> None:
        """Progress for the ε schedule: over episodes when an episode budget is set."""
        if self.episode_budget:
            done = self.completed_episodes / self.episode_budget
            self._current_progress_remaining = max(0.0, 1.0 - done)
        else:
            super()._update_current_progress_remaining(num_timesteps, total_timesteps)

    def _excluded_save_params(self) -> list[str]:
        return [
            *super()._excluded_save_params(),
            "_pending_unsafe",
            "episode_end_hook",
            "episode_counted_hook",
        ]

