"""ipywidgets panels: turn the three knobs of the method and watch one seeded rollout.

The knobs are the AVs' altruism (the SVO angle φ of paper §5), the human drivers'
aggressiveness (a preset, or graded lateral and longitudinal levels, paper §3) and the safety
mask's TTC threshold (paper §7), plus the scenario, the policy and the seed.

The logic is in plain functions that tests call directly:

- :class:`PanelSettings` holds one choice of every knob; ``env_config()`` and ``mask()`` turn
  it into the env's config and the safety mask;
- :func:`run_panel` runs the rollout and returns its metrics, the reward decomposition figure
  and the animation's HTML;
- :class:`RolloutPanel` only lays out the widgets and calls them (``panel.on_run()``).

Policies are looked up by name in :data:`POLICIES`. The scripted baselines are there, and so
are the shipped checkpoints of :mod:`mixedtraffic.checkpoints` as "social (merge)",
"egoistic (merge)", "social (exit)" and "egoistic (exit)" (:data:`LEARNED_POLICIES`;
:data:`DEFAULT_LEARNED` is the one a panel about learned AVs starts with). Another learned policy
joins with ``register_policy("mine", lambda: load_my_checkpoint())``, where the factory returns
anything :func:`~mixedtraffic.policies.as_policy` accepts (an SB3 model with ``predict``
included).

:data:`PHI_POLICY` ("trained at φ") is the one policy that φ drives: each run loads the member
of the φ family (:func:`mixedtraffic.checkpoints.pretrained_phi`) trained in the panel's
scenario nearest to its φ, and says which one; with any other policy φ only rescores the run.
"""

from __future__ import annotations

from collections.abc import Callable, Sequence
from dataclasses import asdict, dataclass, field, replace
from functools import cache, partial
from html import escape
from typing import Any

import gymnasium as gym
import matplotlib.pyplot as plt
from matplotlib.figure import Figure

from mixedtraffic import checkpoints
from mixedtraffic.env.config import safety_mask
from mixedtraffic.evaluation.records import Rollout
from mixedtraffic.evaluation.rollout import run_rollout
from mixedtraffic.gym_ids import SCENARIO_IDS
from mixedtraffic.observations.registry import env_config_for
from mixedtraffic.policies import BY_NAME
from mixedtraffic.rewards.svo import SVOReward
from mixedtraffic.safety.mask import SafetyMask
from mixedtraffic.viz.human_driving import RandomPolicy
from mixedtraffic.viz.plots import animate_rollout, animation_html, reward_decomposition

__all__ = [
    "BEHAVIOUR_CHOICES",
    "CONTROLS",
    "DEFAULT_LEARNED",
    "LEARNED_POLICIES",
    "PHI_POLICY",
    "POLICIES",
    "PanelResult",
    "PanelSettings",
    "RolloutPanel",
    "available_policies",
    "metrics_html",
    "register_policy",
    "run_panel",
]

POLICIES: dict[str, Callable[[], Any]] = {**BY_NAME, "random": lambda: RandomPolicy(0)}
"""Policy factories by name: the scripted policies, random AVs (the mask's stress test: with
the mask off they crash), and what :func:`register_policy` adds (shipped checkpoints)."""

BEHAVIOUR_CHOICES = ("aggressive", "moderate", "conservative", "mixed", "graded")
CONTROLS = (
    "scenario",
    "policy",
    "behaviour",
    "lateral",
    "longitudinal",
    "phi",
    "threshold",
    "seed",
)


def register_policy(name: str, factory: Callable[[], Any]) -> None:
    """Offer a policy in the panels' chooser.

    :param name: label in the dropdown
    :param factory: called at each run, returns a policy :func:`~mixedtraffic.policies.as_policy`
        accepts (scripted ``policy(scene)``, ``act(state)`` or an SB3-style ``predict`` model)
    """
    if not callable(factory):
        raise ValueError(f"factory={factory!r} must be callable and return a policy")
    POLICIES[name] = factory


def available_policies() -> list[str]:
    """Names of the registered policies."""
    return list(POLICIES)


@cache
def _shipped(name: str) -> Any:
    return checkpoints.pretrained(name)


def _register_shipped() -> dict[str, str]:
    """Offer every shipped checkpoint as "<social|egoistic> (<scenario>)"; loaded on first use."""
    labels = {}
    for name in checkpoints.list_pretrained():
        scenario, _, kind = name.partition("-")
        labels[f"{kind} ({scenario})"] = name
        register_policy(f"{kind} ({scenario})", partial(_shipped, name))
    return labels


LEARNED_POLICIES: dict[str, str] = _register_shipped()
"""Chooser label -> shipped checkpoint name (see :mod:`mixedtraffic.checkpoints`)."""

DEFAULT_LEARNED = "social (merge)" if "social (merge)" in LEARNED_POLICIES else "yielding"
"""The policy a panel about learned AVs starts with."""

PHI_POLICY = "trained at φ"
"""The chooser label of the φ family: the policy trained nearest to the panel's φ, in its
scenario."""


def _phi_member(scenario: str = "merge", phi_degrees: float = 45.0) -> Any:
    return checkpoints.pretrained_phi(scenario, phi_degrees)[0]


register_policy(PHI_POLICY, _phi_member)


@dataclass(frozen=True)
class PanelSettings:
    """One setting of every knob.

    :param scenario: "merge" or "exit"
    :param policy: a name in :data:`POLICIES`
    :param behaviour: a preset, "mixed", or "graded" (then ``lateral`` and ``longitudinal``)
    :param lateral: graded MOBIL aggressiveness in [0, 1]
    :param longitudinal: graded IDM aggressiveness in [0, 1]
    :param phi_degrees: SVO angle φ [deg] in [0, 90]
    :param threshold: safety mask TTC threshold [s]; 0 = no mask
    :param seed: episode seed
    :param config: other env config keys (``humans_count``, ``duration``, ...)
    """

    scenario: str = "merge"
    policy: str = "yielding"
    behaviour: str = "aggressive"
    lateral: float = 1.0
    longitudinal: float = 1.0
    phi_degrees: float = 45.0
    threshold: float = 1.5
    seed: int = 0
    config: dict[str, Any] = field(default_factory=dict)

    def __post_init__(self) -> None:
        if self.scenario not in SCENARIO_IDS:
            raise ValueError(
                f"scenario={self.scenario!r} is unknown; choose one of {sorted(SCENARIO_IDS)}"
            )
        if self.policy not in POLICIES:
            raise ValueError(
                f"policy={self.policy!r} is not registered; choose one of {available_policies()}"
            )
        if self.behaviour not in BEHAVIOUR_CHOICES:
            raise ValueError(
                f"behaviour={self.behaviour!r} is unknown; choose one of {list(BEHAVIOUR_CHOICES)}"
            )
        if self.threshold < 0:
            raise ValueError(f"threshold={self.threshold!r} must be >= 0 s")
        if isinstance(self.seed, bool) or not isinstance(self.seed, int) or self.seed < 0:
            raise ValueError(f"seed={self.seed!r} must be an integer >= 0")

    def behaviour_spec(self) -> str | dict[str, float]:
        """The env's ``behaviour`` config value."""
        if self.behaviour == "graded":
            return {"lateral": float(self.lateral), "longitudinal": float(self.longitudinal)}
        return self.behaviour

    def env_config(self) -> dict[str, Any]:
        """The env config: behaviour, an SVO reward at φ, and the mask's scoring threshold."""
        return {
            **self.config,
            "behaviour": self.behaviour_spec(),
            "reward": SVOReward.from_degrees(self.phi_degrees),
            "safety": {"threshold": float(self.threshold)},
        }

    def mask(self) -> SafetyMask | None:
        """The safety mask that replaces unsafe actions (None when ``threshold`` is 0)."""
        return safety_mask(self.config, float(self.threshold))

    def make_env(self, policy: Any = None) -> gym.Env[Any, Any]:
        """A fresh env with these settings (and the observation ``policy`` reads, if learned)."""
        return gym.make(
            SCENARIO_IDS[self.scenario], config=env_config_for(policy, self.env_config())
        )


@dataclass(eq=False)
class PanelResult:
    """What one run shows.

    :param settings: the knobs it ran with
    :param rollout: the recorded episode
    :param metrics: its metrics (see :meth:`Rollout.metrics`)
    :param decomposition: the reward decomposition figure
    :param animation: the animation's HTML (empty when not animated)
    """

    settings: PanelSettings
    rollout: Rollout
    metrics: dict[str, Any]
    decomposition: Figure
    animation: str = ""


def run_panel(settings: PanelSettings, animate: bool = True, every: int = 8) -> PanelResult:
    """Run one seeded rollout with ``settings``: the Run button's callback.

    :param settings: the knobs
    :param animate: also build the animation (a few seconds)
    :param every: animation keeps one simulation frame in ``every``
    """
    if settings.policy == PHI_POLICY:
        policy = _phi_member(settings.scenario, settings.phi_degrees)
    else:
        policy = POLICIES[settings.policy]()
    env = settings.make_env(policy)
    try:
        rollout = run_rollout(env, policy, settings.seed, mask=settings.mask())
    finally:
        env.close()
    figure = reward_decomposition(rollout)
    plt.close(figure)
    html = animation_html(animate_rollout(rollout, every=every)) if animate else ""
    return PanelResult(settings, rollout, rollout.metrics(), figure, html)


def settings_html(settings: PanelSettings, metrics: dict[str, Any]) -> str:
    """One line above a run's results: the policy, whether the mask was on, and what φ does.

    The AVs' actions come from the chosen policy; φ only sets the SVO reward the run is scored
    with (the decomposition below), unless the policy was trained at that φ.
    """
    mask = (
        f"mask on (TTC ≥ {settings.threshold:g} s): {metrics.get('interventions', 0)} interventions"
        if settings.threshold > 0
        else "mask off: unsafe actions are executed"
    )
    if settings.policy == PHI_POLICY:
        trained = checkpoints.nearest_phi(settings.scenario, settings.phi_degrees)
        phi = (
            f"the AVs drive the policy trained at φ = {trained:g}° (nearest to "
            f"{settings.phi_degrees:g}°, {escape(settings.scenario)}); "
            "φ also scores the reward below"
        )
    else:
        phi = (
            f"φ = {settings.phi_degrees:g}° scores the reward below; it does not change what "
            f"{escape(settings.policy)!s} does"
        )
    return f"<p><b>{escape(settings.policy)}</b> · {escape(mask)} · {phi}</p>"


def error_html(error: BaseException) -> str:
    """What a panel shows when its run raised: the error's type and message, and what to do."""
    return (
        "<p style='color:#b00020'><b>The run failed</b>: "
        f"{escape(type(error).__name__)}: {escape(str(error))}</p>"
        "<p>Change the setting the message names and press Run again.</p>"
    )


def metrics_html(metrics: dict[str, Any]) -> str:
    """An episode's metrics as a small HTML table."""
    cells = "".join(
        f"<tr><th style='text-align:left'>{escape(str(k))}</th><td>{escape(_format(v))}</td></tr>"
        for k, v in metrics.items()
    )
    return f"<table>{cells}</table>"


def _format(value: Any) -> str:
    if isinstance(value, float):
        return f"{value:.2f}"
    return "-" if value is None else str(value)


class RolloutPanel:
    """Dropdowns and sliders for the knobs, a Run button, and an output area.

    :param settings: initial values
    :param controls: which knobs to show (a subset of :data:`CONTROLS`); the others keep
        their value from ``settings``
    :param animate: show the animation after each run
    """

    def __init__(
        self,
        settings: PanelSettings | None = None,
        controls: Sequence[str] = CONTROLS,
        animate: bool = True,
    ) -> None:
        import ipywidgets as w

        unknown = sorted(set(controls) - set(CONTROLS))
        if unknown:
            raise ValueError(f"controls {unknown} are unknown; choose among {list(CONTROLS)}")
        self.base = settings or PanelSettings()
        self.animate = animate
        if self.base.policy in LEARNED_POLICIES:
            # load the checkpoint now (cached): the first click only runs
            POLICIES[self.base.policy]()
        self.last_result: PanelResult | None = None
        self.last_error: Exception | None = None  # what the last run raised, if it did
        style = {"description_width": "11em"}
        layout = w.Layout(width="30em")
        base = self.base
        self.inputs: dict[str, Any] = {
            "scenario": w.Dropdown(
                options=sorted(SCENARIO_IDS), value=base.scenario, description="scenario"
            ),
            "policy": w.Dropdown(
                options=available_policies(), value=base.policy, description="AV policy"
            ),
            "behaviour": w.Dropdown(
                options=list(BEHAVIOUR_CHOICES), value=base.behaviour, description="human drivers"
            ),
            "lateral": w.FloatSlider(
                value=base.lateral, min=0, max=1, step=0.1, description="lateral aggressiveness"
            ),
            "longitudinal": w.FloatSlider(
                value=base.longitudinal, min=0, max=1, step=0.1, description="longitudinal aggr."
            ),
            "phi": w.FloatSlider(
                value=base.phi_degrees, min=0, max=90, step=5, description="SVO angle φ [deg]"
            ),
            "threshold": w.FloatSlider(
                value=base.threshold, min=0, max=4, step=0.25, description="TTC threshold [s]"
            ),
            "seed": w.BoundedIntText(value=base.seed, min=0, max=2**31 - 1, description="seed"),
        }
        for control in self.inputs.values():
            control.style, control.layout = style, layout
        self.inputs["behaviour"].observe(self.on_behaviour_change, names="value")
        self.on_behaviour_change()
        self.run_button = w.Button(description="Run", button_style="primary", icon="play")
        self.run_button.on_click(self.on_run)
        self.output = w.Output()
        shown = [self.inputs[c] for c in CONTROLS if c in controls]
        self.widget = w.VBox([*shown, self.run_button, self.output])

    def settings(self) -> PanelSettings:
        """The knobs as currently set in the widgets."""
        values = {name: control.value for name, control in self.inputs.items()}
        return replace(
            self.base,
            scenario=values["scenario"],
            policy=values["policy"],
            behaviour=values["behaviour"],
            lateral=float(values["lateral"]),
            longitudinal=float(values["longitudinal"]),
            phi_degrees=float(values["phi"]),
            threshold=float(values["threshold"]),
            seed=int(values["seed"]),
        )

    def on_behaviour_change(self, change: Any = None) -> None:
        """The graded sliders apply only to the "graded" behaviour."""
        graded = self.inputs["behaviour"].value == "graded"
        self.inputs["lateral"].disabled = not graded
        self.inputs["longitudinal"].disabled = not graded

    def on_run(self, button: Any = None) -> PanelResult | None:
        """Run one rollout with the current knobs and show it in the output area.

        An error (a bad knob, a checkpoint that does not load, ...) is shown in the panel, with
        its type and message, instead of going to JupyterLab's log only; it is kept in
        ``last_error`` and None is returned.
        """
        from IPython.display import HTML, display

        self.run_button.disabled = True
        self.last_error = None
        self.output.clear_output(wait=True)
        with self.output:  # visible while the rollout runs
            display(HTML("<p>running one seeded episode…</p>"))
        try:
            result = run_panel(self.settings(), animate=self.animate)
        except Exception as error:  # shown where the student looks, not swallowed
            self.last_error = error
            self.output.clear_output(wait=True)
            with self.output:
                display(HTML(error_html(error)))
            return None
        finally:
            self.run_button.disabled = False
        self.last_result = result
        self.output.clear_output(wait=True)
        with self.output:
            display(HTML(settings_html(result.settings, result.metrics)))
            display(HTML(metrics_html(result.metrics)))
            if result.animation:
                display(HTML(result.animation))
            display(result.decomposition)
        return result

    def _ipython_display_(self) -> None:
        from IPython.display import display

        display(self.widget)

    def __repr__(self) -> str:
        return f"RolloutPanel({asdict(self.settings())!r})"
