"""One registry of methods: name → how to build the learner from a training config.

``scppl train``, ``scppl reproduce`` and the CLI read this table instead of keeping lists of
their own, so a new method is one :func:`register` call. A builder receives the run's
:class:`~scppl.train.TrainConfig` (read by attribute only: the algorithm classes never see
it) and the run's numpy generator.

Importing this module is cheap (no torch): builders import their algorithm when called, so
the CLI and ``scppl reproduce`` can list methods without loading the learners.
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass
from typing import TYPE_CHECKING, Any

if TYPE_CHECKING:
    import numpy as np

    from scppl.algorithms.base import Algorithm
    from scppl.algorithms.intervention import TakeoverConfig

Builder = Callable[[Any, "np.random.Generator"], "Algorithm"]


@dataclass(frozen=True)
class MethodSpec:
    """A registered method.

    Attributes:
        name: as on the command line (``--method``).
        display: as in tables and figures.
        human_in_the_loop: whether an expert supervises the novice while it drives.
        build: ``(config, rng) → Algorithm``.
        predictive: uses the predictive takeover rule (PPL, SC-PPL, HG-DAgger, PVP).
        optional: a baseline outside the study's five methods (``scppl reproduce`` runs it
            only when named in ``--methods``).
    """

    name: str
    display: str
    human_in_the_loop: bool
    build: Builder
    predictive: bool = False
    optional: bool = False


REGISTRY: dict[str, MethodSpec] = {}
"""Every method by name, in registration order (the tables' order)."""


def register(spec: MethodSpec) -> MethodSpec:
    """Add ``spec`` to :data:`REGISTRY` (a name may be registered once)."""
    if spec.name in REGISTRY:
        raise ValueError(f"method {spec.name!r} is already registered")
    REGISTRY[spec.name] = spec
    return spec


def method_names() -> tuple[str, ...]:
    """Registered method names, in order."""
    return tuple(REGISTRY)


def get(name: str) -> MethodSpec:
    """The method called ``name``; ``ValueError`` naming the choices otherwise."""
    try:
        return REGISTRY[name]
    except KeyError:
        raise ValueError(f"method must be one of {method_names()}, got {name!r}") from None


def build(config: Any, rng: np.random.Generator) -> Algorithm:
    """The learner named by ``config.method``."""
    return get(config.method).build(config, rng)


def _common(config: Any, rng: np.random.Generator) -> dict[str, Any]:
    import torch

    from scppl.policy import PolicyConfig

    return {
        "policy_config": PolicyConfig(lidar_encoder=config.lidar_encoder),
        "capacity": config.steps,
        "batch_size": config.batch_size,
        "grad_steps": config.grad_steps,
        "lr": config.lr,
        "rng": rng,
        "device": torch.device(config.device),
    }


def takeover_config(config: Any) -> TakeoverConfig:
    """The takeover rule's settings from a training config."""
    from scppl.algorithms.intervention import TakeoverConfig

    return TakeoverConfig(
        rule=config.takeover,
        lookahead=config.lookahead,
        latch_steps=config.latch_steps,
        predict_steps=config.predict_steps,
        decide_every=config.decide_every,
        max_tilt_deg=config.max_tilt_deg,
        corridor_m=config.corridor_m,
        min_progress_mps=config.min_progress_mps,
    )


def _preference(strategy: str) -> Builder:
    def build_ppl(config: Any, rng: np.random.Generator) -> Algorithm:
        from scppl.algorithms.ppl import PredictivePreferenceLearning

        return PredictivePreferenceLearning(
            label_strategy=strategy,  # type: ignore[arg-type]
            horizon=config.L,
            beta=config.beta,
            takeover=takeover_config(config),
            pref_weight=config.pref_weight,
            bc_weight=config.bc_weight,
            objective=config.pref_objective,
            bias=config.pref_bias,
            pairs=config.pairs,
            pair_ablation=config.pair_ablation,
            **_common(config, rng),
        )

    return build_ppl


def _bc(c: Any, rng: np.random.Generator) -> Algorithm:
    from scppl.algorithms.bc import BehaviorCloning

    return BehaviorCloning(**_common(c, rng))


def _ensemble_dagger(c: Any, rng: np.random.Generator) -> Algorithm:
    from scppl.algorithms.ensemble_dagger import EnsembleDAgger

    return EnsembleDAgger(members=c.ensemble_size, tau=c.tau, chi=c.chi, **_common(c, rng))


def _moe(c: Any, rng: np.random.Generator) -> Algorithm:
    from scppl.algorithms.moe import MixtureOfExperts

    return MixtureOfExperts(heads=c.ensemble_size, tau=c.tau, chi=c.chi, **_common(c, rng))


def _hg_dagger(c: Any, rng: np.random.Generator) -> Algorithm:
    from scppl.algorithms.hg_dagger import HGDAgger

    return HGDAgger(takeover=takeover_config(c), **_common(c, rng))


def _thrifty_dagger(c: Any, rng: np.random.Generator) -> Algorithm:
    from scppl.algorithms.thrifty_dagger import ThriftyDAgger

    return ThriftyDAgger(members=c.ensemble_size, **_common(c, rng))


def _pvp(c: Any, rng: np.random.Generator) -> Algorithm:
    from scppl.algorithms.pvp import ProxyValuePropagation

    return ProxyValuePropagation(takeover=takeover_config(c), **_common(c, rng))


register(MethodSpec("bc", "BC", False, _bc))
register(MethodSpec("ensemble-dagger", "Ensemble DAgger", True, _ensemble_dagger))
register(MethodSpec("moe", "MoE", True, _moe))
register(MethodSpec("ppl", "PPL", True, _preference("broadcast"), predictive=True))
register(MethodSpec("sc-ppl", "SC-PPL", True, _preference("state_corrected"), predictive=True))
register(MethodSpec("hg-dagger", "HG-DAgger", True, _hg_dagger, predictive=True, optional=True))
register(MethodSpec("thrifty-dagger", "ThriftyDAgger", True, _thrifty_dagger, optional=True))
register(MethodSpec("pvp", "PVP", True, _pvp, predictive=True, optional=True))
