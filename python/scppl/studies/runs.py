"""What a study's runs are made of, whichever study: the setting, the run specs, their
configs and the run directories they live in.

:class:`Setting` is what ``scppl reproduce`` was asked for; each study
(:data:`scppl.studies.registry.STUDIES`) turns it into :class:`RunSpec` s (one training run
each), and :func:`build_config` gives a spec its :class:`~scppl.train.TrainConfig` and run
directory, named by :func:`config_hash`, so a rerun finds the runs that already finished.
"""

from __future__ import annotations

import dataclasses
from collections.abc import Callable, Sequence
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

from scppl import config as env_config
from scppl.algorithms.registry import REGISTRY, method_names
from scppl.errors import ConfigError
from scppl.expert.expert import DEFAULT_EXPERT
from scppl.heldout import EvalRoute, check_training_config, heldout_routes
from scppl.jobs import Evaluation
from scppl.run_hash import config_hash

METHODS = tuple(m.name for m in REGISTRY.values() if not m.optional)
"""The study's training methods, as ``scppl train --method`` names them (the registry's
non-optional ones: what ``scppl reproduce`` runs by default)."""
ALL_METHODS = method_names()
"""Every registered method, the optional baselines included (``--methods`` choices)."""
MAIN_SEEDS = 5
"""Training seeds of the main held-out study: five, so paired intervals can decide its gaps
(:class:`Setting`'s default; each study says its own in :mod:`scppl.studies.registry`)."""
SWEEP_SEEDS = 3
"""Training seeds of the horizon and β sweeps, the ablation's centre and the long-route study."""

Build = Callable[["RunSpec", Path], tuple[Any, Path, str]]
"""How a spec becomes ``(TrainConfig, run_dir, config_hash)``: :func:`build_config`, or a
test's stand-in."""


@dataclass(frozen=True)
class RunSpec:
    """One training run: method, seed, step budget and (PPL/SC-PPL) horizon L and β.

    ``None`` leaves the learner's default, so those runs are the main study's own.
    """

    method: str
    seed: int
    steps: int
    horizon: int | None = None
    beta: float | None = None
    overrides: tuple[tuple[str, Any], ...] = ()
    """Further ``(TrainConfig field, value)`` pairs (the ablation's rows)."""
    tag: str = ""
    """Names the overrides in the run directory (``sc-ppl-s0-latch10``)."""
    route_scale: str | None = None
    """Scale of the training routes (the study's evaluation scale; None: the env default)."""
    expert: str | None = None
    """The expert that labels and takes over (``scppl train --expert``; None: the default).
    Like the route scale it counts in the hash through the config, not the argv, so a run
    made with ``path`` before ``field`` became the default keeps its hash."""

    @property
    def label(self) -> str:
        """``ppl-s0-L4``- or ``ppl-s0-b10``-style prefix of the run directory."""
        label = f"{self.method}-s{self.seed}"
        label += f"-L{self.horizon}" if self.horizon else ""
        label += f"-b{self.beta:g}" if self.beta is not None else ""
        return label + (f"-{self.tag}" if self.tag else "")


@dataclass
class Setting:
    """What ``scppl reproduce`` does (see :func:`scppl.reproduce.add_arguments`)."""

    out: Path = Path("results")
    seeds: int = MAIN_SEEDS
    steps: int = 20_000
    quick: bool = False
    study: str | None = None
    """The ``--study`` name (:data:`scppl.studies.registry.STUDIES`); ``None``: the main study."""
    methods: Sequence[str] = METHODS
    routes: list[EvalRoute] = field(default_factory=heldout_routes)
    workers: int = 2
    max_steps: int | None = None
    record: bool = True
    expert_row: bool = True
    blind_row: bool = True
    """Main study: the blind agent's reference row (its speed chosen on validation routes)."""
    rows: Sequence[str] | None = None
    """Ablation only: run just these rows (``sc-ppl/latch10``; default all)."""
    only_finished: bool = False
    """Train and evaluate nothing: tabulate the runs already trained and evaluated."""
    bc_curve: tuple[int, ...] = (2500, 5000, 10000)
    """Main study: BC also trained on these many expert steps (the label-efficiency curve)."""
    sweep_backend: str = "processes"
    """Where the runs execute: ``processes`` (here) or ``ray`` (see :mod:`scppl.jobs`)."""
    address: str | None = None
    """Ray only: a running cluster (``None``: start a local Ray in-process)."""
    expert: str = DEFAULT_EXPERT
    """The expert of every run, the expert row and every CTE reference (``--expert``)."""
    cpus_per_run: int = 1
    """A run's torch threads and, on Ray, the CPUs its task reserves."""
    ray_cpus: int | None = None
    """A local Ray's CPUs (``None``: the machine's)."""

    @property
    def route_scale(self) -> str:
        """The one route scale of :attr:`routes`; runs train at the scale they are tested at."""
        scales = {r.scale for r in self.routes} or {env_config.EnvConfig().route_scale}
        if len(scales) != 1:
            raise ConfigError(f"a study's routes must share one scale, got {sorted(scales)}")
        return scales.pop()

    @property
    def evaluation(self) -> Evaluation:
        """How the runs (and the expert row) are evaluated."""
        return Evaluation(routes=self.routes, workers=self.workers, max_steps=self.max_steps)


def _argv(spec: RunSpec, *, scale: bool = True) -> list[str]:
    """The ``scppl train`` command line of a run: how a user would train it by hand, and
    (without its route scale, which the hash takes from the config) what the run-directory
    hash is made of with the config's fields."""
    argv = ["--method", spec.method, "--steps", str(spec.steps), "--seed", str(spec.seed)]
    if scale and spec.route_scale is not None:
        argv += ["--route-scale", spec.route_scale]
    if scale and spec.expert is not None:
        argv += ["--expert", spec.expert]
    if spec.horizon is not None:
        argv += ["--L", str(spec.horizon)]
    if spec.beta is not None:
        argv += ["--beta", repr(float(spec.beta))]
    for name, value in spec.overrides:
        flag = "--" + name.replace("_", "-")
        if isinstance(value, tuple | list):  # a sequence option takes its values one by one
            argv += [flag, *(str(v) for v in value)]
        elif isinstance(value, bool):  # a switch: present when on
            argv += [flag] if value else []
        else:
            argv += [flag, repr(value) if isinstance(value, float) else str(value)]
    return argv


def build_config(spec: RunSpec, runs_dir: Path) -> tuple[Any, Path, str]:
    """``(TrainConfig, run_dir, config_hash)`` for a run, built directly from the spec."""
    from scppl import train
    from scppl.train_config import EXPERT_ENTRY_POINTS

    values: dict[str, Any] = {"method": spec.method, "steps": spec.steps, "seed": spec.seed}
    if spec.horizon is not None:
        values["L"] = spec.horizon
    if spec.beta is not None:
        values["beta"] = float(spec.beta)
    for name, value in spec.overrides:  # one the method lacks: TrainConfig's ConfigError
        values[name] = value
    if spec.route_scale is not None:
        values["route_scale"] = spec.route_scale
    if spec.expert is not None:
        values["expert_entry_point"] = EXPERT_ENTRY_POINTS[spec.expert]
    config = train.TrainConfig(**values)
    digest = config_hash(_argv(spec, scale=False), config)
    run_dir = runs_dir / f"{spec.label}-{digest}"
    config = dataclasses.replace(config, out=str(run_dir))
    check_training_config(config)
    return config, run_dir, digest


def matched_overrides(
    dh_size: int, centre_steps: int, update_every: int
) -> tuple[tuple[str, Any], ...]:
    """BC's ``steps`` = ``dh_size`` expert steps, at a ``centre_steps`` run's gradient-step
    count (the ablation's label-matched BC and the main study's label-efficiency curve)."""
    steps = max(int(dh_size), 1)
    every = max(1, round(update_every * steps / centre_steps))
    return (("steps", steps), ("update_every", every))
