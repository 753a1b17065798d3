"""What a training run depends on: :class:`TrainConfig`, and its ``scppl train`` options.

One ``--flag`` per field, its help taken from the field's own text, so the config, the CLI
and ``config.json`` never disagree. :mod:`scppl.train` runs a config; :mod:`scppl.study_runs`
hashes one into a run directory.
"""

from __future__ import annotations

import argparse
import dataclasses
import typing
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any, Literal

from scppl.algorithms import objectives, registry
from scppl.errors import ConfigError
from scppl.routes import ROUTE_SCALES

Method = str
"""A name in :data:`scppl.algorithms.registry.REGISTRY`."""


def _f(default: Any, help: str, **kw: Any) -> Any:
    if isinstance(default, tuple):
        return field(default_factory=lambda: default, metadata={"help": help, **kw})
    return field(default=default, metadata={"help": help, **kw})


@dataclass
class TrainConfig:
    """Everything a training run depends on (stored in ``config.json`` and every checkpoint)."""

    method: Method = _f(
        "sc-ppl", "learner: " + " | ".join(registry.method_names()), choices=registry.method_names()
    )
    steps: int = _f(20000, "environment steps (the data budget, equal for all methods)")
    seed: int = _f(0, "seed of weights, sampling, bootstrap and episode resets")
    out: str | None = _f(None, "run directory (default runs/METHOD-seedSEED)")
    L: int = _f(
        2,
        "PPL/SC-PPL preference horizon: predicted states per takeover step",
        flags=("--L", "--pref-horizon"),
    )
    beta: float = _f(0.1, "PPL/SC-PPL preference temperature β")
    pref_weight: float = _f(1.0, "PPL/SC-PPL weight λ of L_pref relative to L_BC")
    batch_size: int = _f(64, "minibatch size (PPL/SC-PPL: this many from D_h and from D_pref)")
    lr: float = _f(3e-4, "Adam learning rate")
    update_every: int = _f(50, "environment steps between updates")
    grad_steps: int = _f(8, "gradient steps per update")
    checkpoint_every: int = _f(5000, "environment steps between checkpoints (also on exit)")
    log_every: int = _f(100, "environment steps between metrics.csv rows")
    ensemble_size: int = _f(3, "K: Ensemble DAgger members / MoE heads")
    tau: float = _f(0.3, "Ensemble DAgger/MoE: max ‖novice − expert‖ (normalised actions)")
    chi: float = _f(0.1, "Ensemble DAgger/MoE: max ensemble/head spread (normalised actions)")
    pref_objective: str = _f(
        "reference",
        "PPL/SC-PPL preference objective: study | reference | dpo | ipo | slic",
        choices=tuple(objectives.OBJECTIVES),
    )
    pref_bias: float = _f(0.5, "PPL/SC-PPL: bias b of the reference objective (b · log π(a⁻))")
    pairs: Literal["study", "reference"] = _f(
        "reference", "PPL/SC-PPL pairs: study (s̃_i, a⁺ ≻ a_n) | reference (s̃_k, a⁺ ≻ s̃_k+1, a_n)"
    )
    bc_weight: float = _f(1.0, "PPL/SC-PPL weight of L_BC (0: preference loss only)")
    pair_ablation: Literal["none", "random-pos", "random-neg"] = _f(
        "none", "PPL/SC-PPL ablation: replace a⁺ or a⁻ by a uniform random action"
    )
    takeover: Literal["lookahead", "reference"] = _f(
        "reference",
        "PPL/SC-PPL takeover: lookahead (predict every step, latch) | reference (decide every "
        "--decide-every steps from a --predict-steps prediction, hold it)",
    )
    lookahead: int = _f(5, "PPL/SC-PPL lookahead takeover: H, control steps predicted ahead")
    latch_steps: int = _f(5, "PPL/SC-PPL lookahead takeover: steps a takeover lasts")
    predict_steps: int = _f(20, "PPL/SC-PPL reference takeover: control steps predicted ahead")
    decide_every: int = _f(10, "PPL/SC-PPL reference takeover: steps between decisions")
    max_tilt_deg: float = _f(30.0, "PPL/SC-PPL takeover: predicted |roll| or |pitch| limit (deg)")
    corridor_m: float = _f(1.5, "PPL/SC-PPL takeover: predicted cross-track error limit (m)")
    min_progress_mps: float = _f(
        0.1, "PPL/SC-PPL takeover: least mean progress along the path over a prediction (m/s)"
    )
    train_terrain_seeds: tuple[int, ...] = _f(tuple(range(8)), "terrain seeds of training routes")
    train_route_seeds: tuple[int, ...] = _f((0, 1, 2, 3), "route seeds of training routes")
    difficulty: float | None = _f(None, "terrain difficulty override (None: env default)")
    max_episode_steps: int | None = _f(None, "episode step limit override (None: env default)")
    route_scale: str | None = _f(
        None,
        "route preset of the training routes: blocked (walls across every leg, 45–55 m "
        "expert path) | study (the earlier default) | long (about 90 m) (None: env default)",
        choices=tuple(ROUTE_SCALES),
    )
    lidar_encoder: Literal["conv", "mlp"] = _f("conv", "LiDAR encoder of the policy")
    device: str = _f("cpu", "torch device (determinism is guaranteed on cpu)")
    num_threads: int = _f(1, "torch intra-op threads for gradient updates (2+ only on idle cores)")
    inference_threads: int = _f(1, "torch threads while acting (batch-1 nets run best on 1)")
    progress: bool = _f(True, "show the tqdm progress bar")
    tensorboard: bool = _f(False, "also log to TensorBoard (if installed)")
    env_entry_point: str = _f("scppl:TerrainNavEnv", "MODULE:CALLABLE building the env")
    expert_entry_point: str = _f(
        "scppl.expert:FieldExpert", "MODULE:CALLABLE(env.unwrapped) → expert"
    )
    demos: str | None = _f(
        None,
        "Minari dataset (directory or id) whose demonstration steps go into D_h before "
        "training (scppl teleop writes them; bc, hg-dagger, ppl, sc-ppl)",
    )

    def __post_init__(self) -> None:
        if self.method not in registry.REGISTRY:
            raise ConfigError(
                f"method must be one of {registry.method_names()}, got {self.method!r}"
            )
        if self.route_scale is not None and self.route_scale not in ROUTE_SCALES:
            raise ConfigError(
                f"route_scale must be one of {sorted(ROUTE_SCALES)} or None, "
                f"got {self.route_scale!r}"
            )
        if self.pref_objective not in objectives.OBJECTIVES:
            raise ConfigError(
                f"pref_objective must be one of {sorted(objectives.OBJECTIVES)}, "
                f"got {self.pref_objective!r}"
            )
        for name in (
            "steps",
            "L",
            "batch_size",
            "update_every",
            "grad_steps",
            "checkpoint_every",
            "log_every",
            "ensemble_size",
            "num_threads",
            "inference_threads",
            "lookahead",
            "latch_steps",
            "predict_steps",
            "decide_every",
        ):
            if getattr(self, name) < 1:
                raise ConfigError(f"{name} must be >= 1, got {getattr(self, name)}")
        if not self.train_terrain_seeds or not self.train_route_seeds:
            raise ConfigError("train_terrain_seeds and train_route_seeds must be non-empty")
        self.train_terrain_seeds = tuple(int(s) for s in self.train_terrain_seeds)
        self.train_route_seeds = tuple(int(s) for s in self.train_route_seeds)

    @property
    def run_dir(self) -> Path:
        """``out`` or ``runs/METHOD-seedSEED``."""
        return Path(self.out) if self.out else Path("runs") / f"{self.method}-seed{self.seed}"

    def to_dict(self) -> dict[str, Any]:
        """Plain JSON data."""
        d = dataclasses.asdict(self)
        d["train_terrain_seeds"], d["train_route_seeds"] = (
            list(d["train_terrain_seeds"]),
            list(d["train_route_seeds"]),
        )
        return d


EXPERT_ENTRY_POINTS = {"field": "scppl.expert:FieldExpert", "path": "scppl.expert:Expert"}
"""``scppl train --expert KIND``: the ``expert_entry_point`` each expert kind names. ``field``
is the default (:data:`scppl.expert.DEFAULT_EXPERT`); the runs committed before it was were
made with ``path``, and ``--expert path`` gives them back their configs and hashes."""

RESUME_MUTABLE = frozenset(
    {"steps", "out", "checkpoint_every", "log_every", "progress", "tensorboard"}
)
"""Config fields a resumed run may change; all others must match the checkpoint."""


def add_train_arguments(parser: argparse.ArgumentParser) -> None:
    """Add one ``--flag`` per :class:`TrainConfig` field (help from its docs) and ``--resume``."""
    hints = typing.get_type_hints(TrainConfig)
    for f in dataclasses.fields(TrainConfig):
        flags = f.metadata.get("flags", ("--" + f.name.replace("_", "-"),))
        default = f.default if f.default is not dataclasses.MISSING else f.default_factory()
        kw: dict[str, Any] = {
            "dest": f.name,
            "default": default,
            "help": f"{f.metadata['help']} (default: {default})",
        }
        hint, args = hints[f.name], typing.get_args(hints[f.name])
        if "choices" in f.metadata:
            kw["choices"] = f.metadata["choices"]
        if hint is bool:
            kw["action"] = argparse.BooleanOptionalAction
        elif typing.get_origin(hint) is Literal:
            kw["choices"] = args
        elif typing.get_origin(hint) is tuple:
            kw.update(nargs="+", type=args[0])
        else:
            base = next((a for a in args if a is not type(None)), hint) if args else hint
            kw["type"] = base
        parser.add_argument(*flags, **kw)
    parser.add_argument(
        "--expert",
        choices=tuple(EXPERT_ENTRY_POINTS),
        default=None,
        help="the expert that labels and takes over: path (A* + pure pursuit, "
        f"{EXPERT_ENTRY_POINTS['path']}) | field (cost-to-go field, "
        f"{EXPERT_ENTRY_POINTS['field']}); sets --expert-entry-point (default: field)",
    )
    parser.add_argument(
        "--resume", action="store_true", help="continue the run in --out from its last checkpoint"
    )


def config_from_args(ns: argparse.Namespace) -> TrainConfig:
    """Build a :class:`TrainConfig` from arguments added by :func:`add_train_arguments`.

    ``--expert KIND`` sets ``expert_entry_point`` to ``EXPERT_ENTRY_POINTS[KIND]``;
    given beside an ``--expert-entry-point`` that names another expert, it is a ConfigError.
    """
    names = [f.name for f in dataclasses.fields(TrainConfig)]
    values = {n: getattr(ns, n) for n in names if hasattr(ns, n)}
    kind = getattr(ns, "expert", None)
    if kind is not None:
        if kind not in EXPERT_ENTRY_POINTS:
            raise ConfigError(
                f"--expert must be one of {sorted(EXPERT_ENTRY_POINTS)}, got {kind!r}"
            )
        entry = EXPERT_ENTRY_POINTS[kind]
        given = values.get("expert_entry_point", entry)
        if given not in (entry, _default("expert_entry_point")):
            raise ConfigError(f"--expert {kind} ({entry}) contradicts --expert-entry-point {given}")
        values["expert_entry_point"] = entry
    for key in ("train_terrain_seeds", "train_route_seeds"):
        if key in values:
            values[key] = tuple(values[key])
    return TrainConfig(**values)


def _default(name: str) -> Any:
    """:class:`TrainConfig`'s default for field ``name``."""
    f = TrainConfig.__dataclass_fields__[name]
    return f.default if f.default is not dataclasses.MISSING else f.default_factory()  # type: ignore[misc]
