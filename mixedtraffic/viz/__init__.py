"""Seeing the method at work: recorded rollouts, rerun replays, widgets and plots.

- :func:`run_rollout` (from :mod:`mixedtraffic.evaluation.rollout`, the one rollout loop)
  records one seeded episode (every frame, actions, mask interventions, reward terms);
  :func:`as_policy` (:mod:`mixedtraffic.policies`) accepts scripted and learned policies.
- :mod:`mixedtraffic.viz.rerun`: ``record_rollout(env, policy, path, seed)`` writes a ``.rrd``;
  ``show(path)`` replays it in a notebook.
- :mod:`mixedtraffic.viz.plots`: matplotlib figures (road snapshots and animations, reward
  decompositions, learning curves, metric bars with confidence intervals, heatmaps).
- :mod:`mixedtraffic.viz.human_driving`: how the human drivers drove in a rollout (time gaps
  and lane changes per behaviour class), and a random AV policy that stresses the mask.
- :mod:`mixedtraffic.viz.widgets`: ipywidgets panels to turn the knobs (φ, aggressiveness,
  safety threshold, scenario, policy) and run a rollout.

The submodules are imported on demand, so that ``import mixedtraffic`` stays light.
"""

from mixedtraffic.evaluation.records import Rollout
from mixedtraffic.evaluation.rollout import run_rollout
from mixedtraffic.policies.protocol import Policy, PolicyInput, PredictPolicy, as_policy

__all__ = ["Policy", "PolicyInput", "PredictPolicy", "Rollout", "as_policy", "run_rollout"]
