"""The evaluation metrics of paper §8, under their first name: see :mod:`mixedtraffic.evaluation.metrics`."""

from mixedtraffic.evaluation import metrics as _metrics
from mixedtraffic.evaluation.metrics import *  # noqa: F403  (the same names)

__all__ = list(_metrics.__all__)
