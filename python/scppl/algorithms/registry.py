"""The registry of learners: :class:`MethodSpec`, :func:`register`, :func:`get`, :func:`build`.

A learner is one module, ``scppl/algorithms/<method>.py``, holding everything about it: its
config dataclass (a :class:`MethodConfig`: its own hyper-parameters, each with help text),
its :class:`~scppl.algorithms.base.Algorithm` class, and a :func:`register` call with its
display name, colour and capabilities. ``scppl train``, ``scppl reproduce``, the teleop
session, the tables and the figures read this table instead of keeping lists of names.

The built-in learners are the modules of :data:`BUILTIN_MODULES`, imported (torch and all)
on the first read of :data:`REGISTRY`; importing this module alone is cheap. Another module
adds a learner by calling :func:`register` when imported (``scppl train --import MODULE``).
"""

from __future__ import annotations

import dataclasses
import importlib
import sys
from collections.abc import Callable, Iterator, Mapping
from dataclasses import dataclass
from typing import TYPE_CHECKING, Any, ClassVar

if TYPE_CHECKING:
    import numpy as np

    from scppl.algorithms.base import Algorithm

Builder = Callable[[Any, "np.random.Generator"], "Algorithm"]
"""``(TrainConfig, rng) → Algorithm``: ``config.learner`` is the method's own config."""

BUILTIN_MODULES: tuple[str, ...] = (
    "scppl.algorithms.bc",
    "scppl.algorithms.ensemble_dagger",
    "scppl.algorithms.moe",
    "scppl.algorithms.ppl",
    "scppl.algorithms.hg_dagger",
    "scppl.algorithms.thrifty_dagger",
    "scppl.algorithms.pvp",
)
"""The modules that register the built-in learners, in the tables' order."""


def option(default: Any, help: str, **metadata: Any) -> Any:
    """A config field with its ``--flag`` help (``flags=`` / ``choices=`` optional)."""
    if isinstance(default, tuple):
        return dataclasses.field(
            default_factory=lambda: default, metadata={"help": help, **metadata}
        )
    return dataclasses.field(default=default, metadata={"help": help, **metadata})


@dataclass
class MethodConfig:
    """Base of a learner's own hyper-parameters (one ``scppl train --flag`` per field).

    ``POSITIVE`` names the fields that must be ≥ 1. A subclass's ``validate`` may check more
    and raises :class:`~scppl.errors.ConfigError`.
    """

    POSITIVE: ClassVar[tuple[str, ...]] = ()

    def validate(self) -> None:
        """Raise ConfigError on a bad value."""
        from scppl.errors import ConfigError

        for name in self.POSITIVE:
            if getattr(self, name) < 1:
                raise ConfigError(f"{name} must be >= 1, got {getattr(self, name)}")


@dataclass(frozen=True)
class MethodSpec:
    """A registered method.

    Attributes:
        name: as on the command line (``--method``).
        display: as in tables and figures.
        colour: its colour in every figure.
        config: its :class:`MethodConfig` subclass.
        build: ``(TrainConfig, rng) → Algorithm``.
        human_in_the_loop: whether an expert supervises the novice while it drives.
        supervisable: a person can supervise it in ``scppl teleop --supervise``.
        predictive: uses the predictive takeover rule (PPL, SC-PPL, HG-DAgger, PVP).
        keeps_dh: keeps a D_h of expert labels (``demos`` loads into it; its size is the
            run's label count).
        optional: a baseline outside the study's five methods (``scppl reproduce`` runs it
            only when named in ``--methods``).
    """

    name: str
    display: str
    colour: str
    config: type[MethodConfig]
    build: Builder
    human_in_the_loop: bool
    supervisable: bool = False
    predictive: bool = False
    keeps_dh: bool = False
    optional: bool = False


class LazyMapping(Mapping[str, Any]):
    """A read-only mapping that ``load()`` computes at each read (tables derived from
    :data:`REGISTRY` that must not load the learners when their module is imported)."""

    def __init__(self, load: Callable[[], Mapping[str, Any]]) -> None:
        self._read = load

    def __getitem__(self, key: str) -> Any:
        return self._read()[key]

    def __iter__(self) -> Iterator[str]:
        return iter(self._read())

    def __len__(self) -> int:
        return len(self._read())


class _Registry(LazyMapping):
    """Name → :class:`MethodSpec`; the built-in modules load on the first read."""

    def __init__(self) -> None:
        super().__init__(self._load)
        self._specs: dict[str, MethodSpec] = {}
        self._loaded = False

    def _load(self) -> dict[str, MethodSpec]:
        if not self._loaded:
            self._loaded = True
            for module in BUILTIN_MODULES:
                importlib.import_module(module)
        order = {m: i for i, m in enumerate(BUILTIN_MODULES)}
        # Built-ins in BUILTIN_MODULES order (whichever was imported first), then the others.
        keyed = sorted(
            enumerate(self._specs.values()),
            key=lambda e: (order.get(e[1].build.__module__, len(order)), e[0]),
        )
        return {spec.name: spec for _, spec in keyed}

    def add(self, spec: MethodSpec) -> None:
        if spec.name in self._specs:
            raise ValueError(f"method {spec.name!r} is already registered")
        self._specs[spec.name] = spec


REGISTRY: Mapping[str, MethodSpec] = _Registry()
"""Every method by name, in the tables' order (built-ins first, then registered modules)."""


def register(spec: MethodSpec) -> MethodSpec:
    """Add ``spec`` to :data:`REGISTRY` (a name may be registered once)."""
    REGISTRY.add(spec)  # type: ignore[attr-defined]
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


def import_modules(modules: list[str] | tuple[str, ...]) -> None:
    """Import each module (``scppl train --import``), so its :func:`register` calls run."""
    for module in modules:
        if module not in sys.modules:
            importlib.import_module(module)
