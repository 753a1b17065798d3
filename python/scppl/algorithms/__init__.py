"""The learners behind one interface (:class:`~scppl.algorithms.base.Algorithm`) and one
registry (:mod:`scppl.algorithms.registry`); preference objectives in
:mod:`scppl.algorithms.objectives`. Each learner is one module: its config, its class and
its registry entry.

- ``bc``: :class:`BehaviorCloning` — the expert always drives;
- ``ensemble-dagger``: :class:`EnsembleDAgger` — the novice drives iff within τ and χ;
- ``moe``: :class:`MixtureOfExperts` — the same rule over K gated heads;
- ``ppl``: :class:`PredictivePreferenceLearning` (``broadcast``) — predictive takeover;
- ``sc-ppl``: :class:`PredictivePreferenceLearning` (``state_corrected``) — likewise;
- ``hg-dagger``: :class:`HGDAgger` — the same takeover, BC on the takeovers (D_h);
- ``thrifty-dagger``: :class:`ThriftyDAgger` — the novice asks for help when novel or risky;
- ``pvp``: :class:`ProxyValuePropagation` — the same takeover, reward-free TD on proxy values.

Shared parts: :class:`DemoLearner` (a policy on a buffer of expert labels),
:class:`TakeoverGate` (the predictive takeover as a component) and
:mod:`scppl.algorithms.critics` (twin Q heads, Polyak targets).
"""

from __future__ import annotations

import importlib
from typing import Any

from scppl.algorithms.registry import REGISTRY, MethodConfig, MethodSpec, method_names, register

# Loaded on first use (PEP 562), so importing the registry does not import torch.
_LAZY = {
    "Algorithm": "base",
    "Decision": "base",
    "DemoLearner": "base",
    "StepContext": "base",
    "Stopwatch": "base",
    "BehaviorCloning": "bc",
    "EnsembleDAgger": "ensemble_dagger",
    "HGDAgger": "hg_dagger",
    "PredictiveTakeover": "intervention",
    "TakeoverConfig": "intervention",
    "TakeoverGate": "intervention",
    "MixtureOfExperts": "moe",
    "PredictivePreferenceLearning": "ppl",
    "ProxyValuePropagation": "pvp",
    "ThriftyDAgger": "thrifty_dagger",
}


def __getattr__(name: str) -> Any:
    if name == "METHODS":  # method names accepted by scppl.train (loads the learners)
        return method_names()
    if name in _LAZY:
        return getattr(importlib.import_module(f"scppl.algorithms.{_LAZY[name]}"), name)
    raise AttributeError(f"module 'scppl.algorithms' has no attribute {name!r}")


__all__ = [
    "METHODS",
    "REGISTRY",
    "Algorithm",
    "BehaviorCloning",
    "Decision",
    "DemoLearner",
    "EnsembleDAgger",
    "HGDAgger",
    "MethodConfig",
    "MethodSpec",
    "MixtureOfExperts",
    "PredictivePreferenceLearning",
    "PredictiveTakeover",
    "ProxyValuePropagation",
    "StepContext",
    "Stopwatch",
    "TakeoverConfig",
    "TakeoverGate",
    "ThriftyDAgger",
    "method_names",
    "register",
]
