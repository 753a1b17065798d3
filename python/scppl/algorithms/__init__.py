"""The five learners of the study behind one interface (:class:`~scppl.algorithms.base.Algorithm`).

- ``bc``: :class:`BehaviorCloning` — the expert always drives;
- ``ensemble-dagger``: :class:`EnsembleDAgger` — the novice drives iff within τ and χ;
- ``moe``: :class:`MixtureOfExperts` — the same rule over K gated heads;
- ``ppl``: :class:`PredictivePreferenceLearning` (``broadcast``) — predictive takeover;
- ``sc-ppl``: :class:`PredictivePreferenceLearning` (``state_corrected``) — likewise.
"""

from scppl.algorithms.base import Algorithm, Decision, StepContext, Stopwatch
from scppl.algorithms.bc import BehaviorCloning
from scppl.algorithms.ensemble_dagger import EnsembleDAgger
from scppl.algorithms.intervention import PredictiveTakeover, TakeoverConfig
from scppl.algorithms.moe import MixtureOfExperts
from scppl.algorithms.ppl import PredictivePreferenceLearning

METHODS: tuple[str, ...] = ("bc", "ensemble-dagger", "moe", "ppl", "sc-ppl")
"""Method names accepted by :mod:`scppl.train`."""

__all__ = [
    "METHODS",
    "Algorithm",
    "BehaviorCloning",
    "Decision",
    "EnsembleDAgger",
    "MixtureOfExperts",
    "PredictivePreferenceLearning",
    "PredictiveTakeover",
    "StepContext",
    "Stopwatch",
    "TakeoverConfig",
]
