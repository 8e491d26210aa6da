"""Per-agent observations, paper §4, computed for all AVs at once in numpy from a :class:`Scene`.

Every observation model has the same small interface, so that the env does not care which one
it holds:

- ``space()``: the gymnasium space of *one* agent's observation;
- ``reset(scene)``: called at episode start (clears any history);
- ``observe(scene)``: an array ``(N, *space.shape)``, one row per AV in agent order.

``observation_from_config({"type": ..., **params})`` builds one from the env config.

:class:`KinematicsObservation` is the fast vector observation: the ego row followed by the
``vehicles_count`` nearest other vehicles within ``perception_range``, each as::

    [presence, dx, dy, dvx, dvy, is_av, is_hv, is_mission]

with positions relative to the ego divided by ``perception_range`` and velocities relative to
the ego divided by ``speed_scale``. The ego row holds its own absolute velocity instead
(``vx / speed_scale``, ``vy / speed_scale``) and its own type (AV). Missing rows are zeros, and
every value is clipped to [-3, 3] (the Box bounds).
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Any, Protocol

import numpy as np
from gymnasium import spaces

from mixedtraffic.observations.velocity_map import VelocityMap
from mixedtraffic.scene import AV, HV, MISSION, Scene

__all__ = [
    "KINEMATICS_FEATURES",
    "KinematicsObservation",
    "ObservationModel",
    "VelocityMap",
    "env_config_for",
    "observation_from_config",
    "policy_observation",
    "register_observation",
]

CLIP = 3.0  # every kinematic feature is clipped to [-3, 3]
KINEMATICS_FEATURES = ("presence", "dx", "dy", "dvx", "dvy", "is_av", "is_hv", "is_mission")


class ObservationModel(Protocol):
    """What the env needs from an observation model."""

    def space(self) -> spaces.Box: ...

    def reset(self, scene: Scene) -> None: ...

    def observe(self, scene: Scene) -> np.ndarray: ...


@dataclass
class KinematicsObservation:
    """Fixed-size kinematic vector of the nearest vehicles, relative to each AV.

    :param vehicles_count: other vehicles listed per agent (nearest first)
    :param perception_range: only vehicles closer than this are observed [m]
    :param speed_scale: velocity normalisation [m/s]
    """

    vehicles_count: int = 10
    perception_range: float = 100.0  # [m]
    speed_scale: float = 30.0  # [m/s]

    def __post_init__(self) -> None:
        if isinstance(self.vehicles_count, bool) or not isinstance(self.vehicles_count, int):
            raise ValueError(f"vehicles_count={self.vehicles_count!r} must be an integer >= 1")
        if self.vehicles_count < 1:
            raise ValueError(f"vehicles_count={self.vehicles_count!r} must be an integer >= 1")
        for key in ("perception_range", "speed_scale"):
            value = getattr(self, key)
            if not (isinstance(value, int | float) and value > 0):
                raise ValueError(f"{key}={value!r} must be a positive number")

    @property
    def shape(self) -> tuple[int, int]:
        return (self.vehicles_count + 1, len(KINEMATICS_FEATURES))

    def space(self) -> spaces.Box:
        return spaces.Box(low=-CLIP, high=CLIP, shape=self.shape, dtype=np.float32)

    def reset(self, scene: Scene) -> None:
        """Stateless: nothing to clear."""

    def observe(self, scene: Scene) -> np.ndarray:
        agents = scene.agents
        n_agents, k = agents.size, self.vehicles_count
        out = np.zeros((n_agents, *self.shape), dtype=np.float32)
        if n_agents == 0:
            return out
        ego_pos = scene.position[agents]  # (N, 2)
        ego_vel = scene.velocity[agents]
        rel_pos = scene.position[None, :, :] - ego_pos[:, None, :]  # (N, n, 2)
        rel_vel = scene.velocity[None, :, :] - ego_vel[:, None, :]
        distance = np.hypot(rel_pos[..., 0], rel_pos[..., 1])
        distance[np.arange(n_agents), agents] = np.inf  # not oneself
        distance[distance > self.perception_range] = np.inf
        order = np.argsort(distance, axis=1, kind="stable")[:, :k]  # (N, k) nearest first
        rows = np.arange(n_agents)[:, None]
        visible = np.isfinite(distance[rows, order])  # (N, k)
        kinds = scene.kind[order]
        block = np.concatenate(
            [
                visible[..., None],
                rel_pos[rows, order] / self.perception_range,
                rel_vel[rows, order] / self.speed_scale,
                (kinds == AV)[..., None],
                (kinds == HV)[..., None],
                (kinds == MISSION)[..., None],
            ],
            axis=-1,
        )
        out[:, 1 : order.shape[1] + 1] = block * visible[..., None]
        out[:, 0, 0] = 1.0
        out[:, 0, 3:5] = ego_vel / self.speed_scale
        out[:, 0, 5] = 1.0
        np.clip(out, -CLIP, CLIP, out=out)
        return out


_REGISTRY: dict[str, type] = {"kinematics": KinematicsObservation, "velocity_map": VelocityMap}


def register_observation(name: str, cls: type) -> None:
    """Make ``cls`` available as ``{"type": name}`` in the env's observation config."""
    _REGISTRY[name] = cls


def observation_from_config(config: dict[str, Any] | ObservationModel) -> ObservationModel:
    """Build an observation model from ``{"type": name, **params}`` (or pass one through)."""
    if not isinstance(config, dict):
        if all(hasattr(config, m) for m in ("space", "reset", "observe")):
            return config
        raise ValueError(
            f"observation={config!r} must be a dict with a 'type' or an observation model"
        )
    params = dict(config)
    kind = params.pop("type", None)
    if not isinstance(kind, str) or kind not in _REGISTRY:
        raise ValueError(f"observation type={kind!r} is unknown; choose one of {sorted(_REGISTRY)}")
    cls = _REGISTRY[kind]
    allowed = set(getattr(cls, "__dataclass_fields__", {}))
    unknown = set(params) - allowed
    if unknown:
        raise ValueError(
            f"observation {kind!r} got unknown keys {sorted(unknown)}; allowed: {sorted(allowed)}"
        )
    model: ObservationModel = cls(**params)
    return model


def policy_observation(policy: Any) -> dict[str, Any] | None:
    """The ``observation`` config a learned policy reads, or None (scripted policies read the
    scene).

    A :class:`~mixedtraffic.learning.SafeDQN` carries it as ``observation_config``; an adapter
    around a model (``.model``) answers for its model.
    """
    for candidate in (policy, getattr(policy, "model", None)):
        config = getattr(candidate, "observation_config", None)
        if isinstance(config, dict):
            return dict(config)
    return None


def env_config_for(policy: Any, config: dict[str, Any] | None = None) -> dict[str, Any]:
    """``config`` with the observation ``policy`` reads, so that the env feeds it what it learned
    on.

    :param policy: any policy; only a learned one (see :func:`policy_observation`) changes the
        config
    :param config: env config overrides; its own ``observation`` is kept if it is of the same type
    :raises ValueError: if ``config`` asks for another observation type than the policy reads
    """
    result = dict(config or {})
    needed = policy_observation(policy)
    if needed is None:
        return result
    given = result.get("observation")
    if given is None:
        result["observation"] = needed
    elif not isinstance(given, dict) or given.get("type") != needed.get("type"):
        raise ValueError(
            f"config observation={given!r}, but the policy reads observation type "
            f"{needed.get('type')!r}; "
            "leave observation out (the policy's is used) or give one of that type"
        )
    return result
