"""Semi-sequential training (paper §6): frozen partners, syncs, learner rotation, shared
experience."""

from __future__ import annotations

from typing import Any

import numpy as np
import torch as th
from stable_baselines3.common.callbacks import BaseCallback
from torch import nn

from mixedtraffic.learning import FrozenPartners, SemiSequentialTrainer

th.set_num_threads(1)

SMALL = {"controlled_vehicles": 3, "humans_count": 6, "duration": 5, "behaviour": "aggressive"}
AGENT = {"prefill_episodes": 1, "buffer_size": 300, "batch_size": 8}


def parameters(network: nn.Module) -> list[np.ndarray]:
    return [p.detach().cpu().numpy().copy() for p in network.parameters()]


def same(a: list[np.ndarray], b: list[np.ndarray]) -> bool:
    return all(np.array_equal(x, y) for x, y in zip(a, b, strict=True))


class Recorder(BaseCallback):
    """After every step: the frozen and learner weights, the sync count, the learner, the info."""

    def __init__(self, trainer: SemiSequentialTrainer) -> None:
        super().__init__()
        self.trainer = trainer
        self.rows: list[dict[str, Any]] = []

    def _on_step(self) -> bool:
        self.rows.append(
            {
                "frozen": parameters(self.trainer.frozen_network),
                "learner": parameters(self.trainer.model.q_net),
                "syncs": self.trainer.syncs,
                "info": self.locals["infos"][0],
                "done": bool(self.locals["dones"][0]),
            }
        )
        return True


def test_frozen_copy_is_fixed_between_syncs_and_equals_the_learner_after_one() -> None:
    trainer = SemiSequentialTrainer("mixedtraffic/merge-v0", SMALL, AGENT, rotation_steps=7, seed=1)
    recorder = Recorder(trainer)
    trainer.train(steps=30, callbacks=[recorder])
    rows = recorder.rows
    assert trainer.syncs == 4 and trainer.model._n_updates > 0
    for before, after in zip(rows, rows[1:], strict=False):
        if after["syncs"] == before["syncs"]:
            assert same(before["frozen"], after["frozen"])  # no change between syncs
        else:
            assert same(after["frozen"], after["learner"])  # w⁻ == w⁺ right after a sync
    assert not same(rows[-1]["frozen"], rows[-1]["learner"])  # the learner moved on since


def test_learner_role_rotates_only_at_episode_starts() -> None:
    trainer = SemiSequentialTrainer("mixedtraffic/merge-v0", SMALL, AGENT, rotation_steps=3, seed=2)
    recorder = Recorder(trainer)
    trainer.train(episodes=5, callbacks=[recorder])
    episodes: list[set[int]] = [set()]
    for row in recorder.rows:
        episodes[-1].add(row["info"]["learner"])
        if row["done"]:
            episodes.append(set())
    finished = [e for e in episodes if e]
    assert all(len(learners) == 1 for learners in finished)  # one learner per episode
    sequence = [next(iter(e)) for e in finished]
    assert len(set(sequence)) > 1 and set(sequence) <= {0, 1, 2}


def test_partners_act_in_one_batched_forward_pass_greedy_among_safe_actions() -> None:
    trainer = SemiSequentialTrainer(
        "mixedtraffic/merge-v0", SMALL, AGENT, rotation_steps=50, seed=3
    )

    class Counting(nn.Module):
        def __init__(self, inner: nn.Module) -> None:
            super().__init__()
            self.inner, self.calls, self.batch = inner, 0, 0

        def forward(self, x: th.Tensor) -> th.Tensor:
            self.calls += 1
            self.batch = x.shape[0]
            out: th.Tensor = self.inner(x)
            return out

    counting = Counting(trainer.frozen_network)
    partners = trainer.partners
    partners.network = counting
    env = trainer.multi_agent
    observations, _ = env.reset(seed=0)
    actions = partners([observations[1], observations[2]], [1, 2])
    assert counting.calls == 1 and counting.batch == 2
    q = trainer.frozen_network(th.as_tensor(np.stack(observations[1:]))).detach().numpy()
    mask = env.action_masks()[1:]
    expected = [
        int(np.where(m, row, -np.inf).argmax()) if m.any() else None
        for row, m in zip(q, mask, strict=True)
    ]
    for action, wanted in zip(actions, expected, strict=True):
        if wanted is not None:
            assert action == wanted
    assert set(partners.last_proposed) == {1, 2}
    assert isinstance(FrozenPartners(counting, env)([observations[0]], [0])[0], int)


def test_shared_experience_adds_the_partners_transitions() -> None:
    alone = SemiSequentialTrainer("mixedtraffic/merge-v0", SMALL, AGENT, rotation_steps=50, seed=4)
    alone.train(steps=20)
    shared = SemiSequentialTrainer(
        "mixedtraffic/merge-v0", SMALL, AGENT, rotation_steps=50, share_experience=True, seed=4
    )
    shared.train(steps=20)
    own = alone.model.replay_buffer.added_count - alone.model.unsafe_stored_count  # type: ignore[union-attr]
    assert own == 20
    with_partners = shared.model.replay_buffer.added_count - shared.model.unsafe_stored_count  # type: ignore[union-attr]
    assert with_partners > 2 * own  # two partners drive alongside the learner
