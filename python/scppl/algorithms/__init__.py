"""The learners behind one interface (:class:`~scppl.algorithms.base.Algorithm`) and one
registry (:mod:`scppl.algorithms.registry`); preference objectives in
:mod:`scppl.algorithms.objectives`.

- ``bc``: :class:`BehaviorCloning` — the expert always drives;
- ``ensemble-dagger``: :class:`EnsembleDAgger` — the novice drives iff within τ and χ;
- ``moe``: :class:`MixtureOfExperts` — the same rule over K gated heads;
- ``ppl``: :class:`PredictivePreferenceLearning` (``broadcast``) — predictive takeover;
- ``sc-ppl``: :class:`PredictivePreferenceLearning` (``state_corrected``) — likewise.
"""

from __future__ import annotations

import importlib
from typing import Any

from scppl.algorithms.registry import REGISTRY, MethodSpec, method_names, register

METHODS: tuple[str, ...] = method_names()
"""Method names accepted by :mod:`scppl.train` (the registry's, at import time)."""

# Loaded on first use (PEP 562), so importing the registry does not import torch.
_LAZY = {
    "Algorithm": "base",
    "Decision": "base",
    "StepContext": "base",
    "Stopwatch": "base",
    "BehaviorCloning": "bc",
    "EnsembleDAgger": "ensemble_dagger",
    "PredictiveTakeover": "intervention",
    "TakeoverConfig": "intervention",
    "MixtureOfExperts": "moe",
    "PredictivePreferenceLearning": "ppl",
}


def __getattr__(name: str) -> Any:
    if name in _LAZY:
        return getattr(importlib.import_module(f"scppl.algorithms.{_LAZY[name]}"), name)
    raise AttributeError(f"module 'scppl.algorithms' has no attribute {name!r}")


__all__ = [
    "METHODS",
    "Algorithm",
    "BehaviorCloning",
    "Decision",
    "MethodSpec",
    "REGISTRY",
    "EnsembleDAgger",
    "MixtureOfExperts",
    "PredictivePreferenceLearning",
    "PredictiveTakeover",
    "StepContext",
    "Stopwatch",
    "TakeoverConfig",
    "method_names",
    "register",
]
