"""What a training run depends on: :class:`TrainConfig`, and its ``scppl train`` options.

A config is three parts: the fields every run has (method, budget, schedule, seeds,
devices, entry points), the environment overrides (:class:`EnvOverrides`) and the method's
own config (``learner``: the :class:`~scppl.algorithms.registry.MethodConfig` its registry
entry names, e.g. :class:`~scppl.algorithms.ppl.PPLConfig`). Construction stays flat:
``TrainConfig(method="sc-ppl", L=4, beta=0.2, route_scale="blocked")`` routes each keyword
to its part, and a keyword the method does not have is a ConfigError naming both; reading is
flat too (``config.L``, ``config.route_scale``). ``config.json`` holds the flat fields of
the three parts; :meth:`TrainConfig.from_dict` also reads the older files that held every
method's fields. One ``--flag`` per field, its help taken from the field's own text, so the
config, the CLI and ``config.json`` never disagree. :mod:`scppl.train` runs a config;
:mod:`scppl.run_hash` hashes one into a run directory.
"""

from __future__ import annotations

import argparse
import dataclasses
import typing
from collections.abc import Mapping, Sequence
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any, Literal

from scppl import augment
from scppl.algorithms import registry
from scppl.algorithms.registry import MethodConfig, option
from scppl.errors import ConfigError
from scppl.routes import LEGACY_ROUTE_SCALE, ROUTE_SCALES

Method = str
"""A name in :data:`scppl.algorithms.registry.REGISTRY`."""
DEFAULT_METHOD = "sc-ppl"


@dataclass
class EnvOverrides:
    """The environment settings a run may override (``None``: the env's default)."""

    difficulty: float | None = option(None, "terrain difficulty override (None: env default)")
    max_episode_steps: int | None = option(None, "episode step limit override (None: env default)")
    route_scale: str | None = option(
        None,
        "route preset of the training routes: blocked (walls across every leg, 45–55 m "
        "expert path) | study (the earlier default) | long (about 90 m) (None: env default)",
        choices=tuple(ROUTE_SCALES),
    )

    def validate(self) -> None:
        """Raise ConfigError on an unknown route scale."""
        if self.route_scale is not None and self.route_scale not in ROUTE_SCALES:
            raise ConfigError(
                f"route_scale must be one of {sorted(ROUTE_SCALES)} or None, "
                f"got {self.route_scale!r}"
            )


def _default_learner() -> MethodConfig:
    return registry.get(DEFAULT_METHOD).config()


@dataclass(init=False)
class TrainConfig:
    """Everything a training run depends on (stored in ``config.json`` and every checkpoint).

    ``TrainConfig(method, **flat)``: each keyword goes to the common fields, to ``env`` or to
    ``learner``; ``env=`` and ``learner=`` may also be given whole (``dataclasses.replace``
    does), the flat keywords then override their fields.
    """

    method: Method = option(DEFAULT_METHOD, "learner (scppl train --method M --help: its options)")
    steps: int = option(20000, "environment steps (the data budget, equal for all methods)")
    seed: int = option(0, "seed of weights, sampling, bootstrap and episode resets")
    out: str | None = option(None, "run directory (default runs/METHOD-seedSEED)")
    batch_size: int = option(64, "minibatch size (PPL/SC-PPL: this many from D_h and from D_pref)")
    lr: float = option(3e-4, "Adam learning rate")
    update_every: int = option(50, "environment steps between updates")
    grad_steps: int = option(8, "gradient steps per update")
    image_shift: int = option(
        0,
        "random-shift augmentation of the camera in updates: pad by this many pixels "
        "(replicate border), crop back at a random offset (0: off)",
    )
    checkpoint_every: int = option(5000, "environment steps between checkpoints (also on exit)")
    log_every: int = option(100, "environment steps between metrics.csv rows")
    train_terrain_seeds: tuple[int, ...] = option(
        tuple(range(8)), "terrain seeds of training routes"
    )
    train_route_seeds: tuple[int, ...] = option((0, 1, 2, 3), "route seeds of training routes")
    lidar_encoder: Literal["conv", "mlp"] = option("conv", "LiDAR encoder of the policy")
    proprioception: bool = option(
        False,
        "policy also sees wheel odometry and the previous action (a fifth observation entry)",
    )
    previous_action: bool = option(
        True,
        "with --proprioception: its encoder also reads the previous action (--no-previous-"
        "action: wheel odometry only; a policy that sees its last action tends to copy it)",
    )
    device: str = option("cpu", "torch device (determinism is guaranteed on cpu)")
    num_threads: int = option(
        1, "torch intra-op threads for gradient updates (2+ only on idle cores)"
    )
    inference_threads: int = option(1, "torch threads while acting (batch-1 nets run best on 1)")
    progress: bool = option(True, "show the tqdm progress bar")
    tensorboard: bool = option(False, "also log to TensorBoard (if installed)")
    env_entry_point: str = option("scppl:TerrainNavEnv", "MODULE:CALLABLE building the env")
    expert_entry_point: str = option(
        "scppl.expert:FieldExpert", "MODULE:CALLABLE(env.unwrapped) → expert"
    )
    demos: str | None = option(
        None,
        "Minari dataset (directory or id) whose demonstration steps go into D_h before "
        "training (scppl teleop writes them; the methods that keep a D_h)",
    )
    env: EnvOverrides = field(default_factory=EnvOverrides, metadata={"part": True})
    learner: MethodConfig = field(default_factory=_default_learner, metadata={"part": True})

    def __init__(
        self,
        method: Method = DEFAULT_METHOD,
        *,
        env: EnvOverrides | None = None,
        learner: MethodConfig | None = None,
        **values: Any,
    ) -> None:
        try:
            spec = registry.get(method)
        except ValueError as err:
            raise ConfigError(str(err)) from None
        if learner is not None and type(learner) is not spec.config:
            # another method's config (``replace(config, method=...)``): keep what both share
            shared = {f.name for f in dataclasses.fields(spec.config)}
            learner = spec.config(
                **{k: v for k, v in dataclasses.asdict(learner).items() if k in shared}
            )
        parts: dict[str, dict[str, Any]] = {"common": {}, "env": {}, "learner": {}}
        names = {
            "env": {f.name for f in dataclasses.fields(EnvOverrides)},
            "learner": {f.name for f in dataclasses.fields(spec.config)},
        }
        for key, value in values.items():
            part = next((p for p, ns in names.items() if key in ns), None)
            if part is None and key not in COMMON_FIELDS:
                raise ConfigError(
                    f"TrainConfig for method {method!r} has no field {key!r} "
                    f"(its own: {sorted(names['learner']) or 'none'})"
                )
            parts[part or "common"][key] = value
        for f in dataclasses.fields(self):
            if f.name in COMMON_FIELDS:
                default = _field_default(f)
                object.__setattr__(self, f.name, parts["common"].get(f.name, default))
        object.__setattr__(self, "method", method)
        object.__setattr__(self, "env", dataclasses.replace(env or EnvOverrides(), **parts["env"]))
        object.__setattr__(
            self, "learner", dataclasses.replace(learner or spec.config(), **parts["learner"])
        )
        self._validate()

    def _validate(self) -> None:
        for name in (
            "steps",
            "batch_size",
            "update_every",
            "grad_steps",
            "checkpoint_every",
            "log_every",
            "num_threads",
            "inference_threads",
        ):
            if getattr(self, name) < 1:
                raise ConfigError(f"{name} must be >= 1, got {getattr(self, name)}")
        if not 0 <= self.image_shift <= augment.MAX_SHIFT:
            raise ConfigError(
                f"image_shift must be in [0, {augment.MAX_SHIFT}] pixels, got {self.image_shift}"
            )
        if not self.previous_action and not self.proprioception:
            raise ConfigError("previous_action=False needs proprioception=True")
        if not self.train_terrain_seeds or not self.train_route_seeds:
            raise ConfigError("train_terrain_seeds and train_route_seeds must be non-empty")
        self.train_terrain_seeds = tuple(int(s) for s in self.train_terrain_seeds)
        self.train_route_seeds = tuple(int(s) for s in self.train_route_seeds)
        self.env.validate()
        self.learner.validate()

    def __getattr__(self, name: str) -> Any:
        # Only reached for names that are not common fields: the env's, then the method's.
        parts = [self.__dict__[p] for p in ("env", "learner") if p in self.__dict__]
        for part in parts:
            if name in part.__dataclass_fields__:
                return getattr(part, name)
        method = self.__dict__.get("method")
        raise AttributeError(f"TrainConfig for method {method!r} has no field {name!r}")

    def __setattr__(self, name: str, value: Any) -> None:
        for part in ("env", "learner"):
            obj = self.__dict__.get(part)
            if obj is not None and name in obj.__dataclass_fields__:
                setattr(obj, name, value)
                return
        object.__setattr__(self, name, value)

    @property
    def run_dir(self) -> Path:
        """``out`` or ``runs/METHOD-seedSEED``."""
        return Path(self.out) if self.out else Path("runs") / f"{self.method}-seed{self.seed}"

    def to_dict(self) -> dict[str, Any]:
        """Plain JSON data: the common fields, the env overrides and the method's own, flat."""
        d = {name: getattr(self, name) for name in COMMON_FIELDS}
        d.update(dataclasses.asdict(self.env))
        d.update(dataclasses.asdict(self.learner))
        for k, v in d.items():
            if isinstance(v, tuple):
                d[k] = list(v)
        return d

    @classmethod
    def from_dict(cls, data: Mapping[str, Any]) -> TrainConfig:
        """The config of a ``config.json`` (or a checkpoint's): today's flat files and the
        older ones, which held every method's fields (those of other methods are dropped), and
        the oldest, from before route scales, whose runs drove LEGACY_ROUTE_SCALE routes."""
        method = data.get("method", DEFAULT_METHOD)
        own = set(cls.field_names(method))
        values = {k: v for k, v in data.items() if k in own and k != "method"}
        values.setdefault("route_scale", LEGACY_ROUTE_SCALE)
        for k, v in values.items():
            if isinstance(v, list):
                values[k] = tuple(v)
        return cls(method, **values)

    @staticmethod
    def field_names(method: str) -> tuple[str, ...]:
        """The flat field names of a config of ``method``: common, env, the method's."""
        spec = registry.get(method)
        return (
            *COMMON_FIELDS,
            *(f.name for f in dataclasses.fields(EnvOverrides)),
            *(f.name for f in dataclasses.fields(spec.config)),
        )


COMMON_FIELDS: tuple[str, ...] = tuple(
    f.name for f in dataclasses.fields(TrainConfig) if not f.metadata.get("part")
)
"""The fields every run has (not the env's nor the method's)."""


def _field_default(f: dataclasses.Field) -> Any:
    return f.default if f.default is not dataclasses.MISSING else f.default_factory()  # type: ignore[misc]


EXPERT_ENTRY_POINTS = {"field": "scppl.expert:FieldExpert", "path": "scppl.expert:Expert"}
"""``scppl train --expert KIND``: the ``expert_entry_point`` each expert kind names. ``field``
is the default (:data:`scppl.expert.DEFAULT_EXPERT`); the runs committed before it was were
made with ``path``, and ``--expert path`` gives them back their configs and hashes."""

RESUME_MUTABLE = frozenset(
    {"steps", "out", "checkpoint_every", "log_every", "progress", "tensorboard"}
)
"""Config fields a resumed run may change; all others must match the checkpoint."""


def _add_fields(
    parser: argparse.ArgumentParser | Any, cls: type, *, given_only: bool = False
) -> None:
    """One ``--flag`` per field of dataclass ``cls`` (help from its metadata). With
    ``given_only`` the flag is hidden and sets its dest only when given."""
    hints = typing.get_type_hints(cls)
    taken = parser._option_string_actions if hasattr(parser, "_option_string_actions") else {}
    for f in dataclasses.fields(cls):
        if f.metadata.get("part") or f.name == "method" or not f.init:
            continue
        flags = f.metadata.get("flags", ("--" + f.name.replace("_", "-"),))
        if any(flag in taken for flag in flags):
            continue  # a name another method shares (the union parser adds it once)
        default = _field_default(f)
        text = f"{f.metadata['help']} (default: {default})"
        kw: dict[str, Any] = {
            "dest": f.name,
            "default": argparse.SUPPRESS if given_only else default,
            "help": argparse.SUPPRESS if given_only else text,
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


def add_train_arguments(
    parser: argparse.ArgumentParser, method: str | None = None, argv: Sequence[str] = ()
) -> None:
    """Add ``--method``, one ``--flag`` per common and env field, the method's own options,
    ``--expert``, ``--import`` and ``--resume``.

    With ``method`` the options are that method's (``scppl train --method M --help``);
    without, every registered method's options are accepted but not listed (each sets its
    field only when given, and one the chosen method lacks is a ConfigError). ``argv``, the
    command line to be parsed, is read first for ``--import MODULE`` (imported, so that its
    learners register) and, without ``method``, for ``--method``.
    """
    pre = argparse.ArgumentParser(add_help=False)
    pre.add_argument("--method", default=None)
    pre.add_argument("--import", dest="imports", action="append", default=[])
    known, _ = pre.parse_known_args(list(argv))
    registry.import_modules(known.imports)  # before the method choices are listed
    if method is None and known.method in registry.REGISTRY:
        method = known.method
    names = registry.method_names()
    parser.add_argument(
        "--method",
        dest="method",
        default=method or DEFAULT_METHOD,
        choices=names,
        help=f"learner: {' | '.join(names)} (default: {DEFAULT_METHOD}); "
        "with --help, --method M lists M's own options",
    )
    _add_fields(parser, TrainConfig)
    _add_fields(parser, EnvOverrides)
    if method is not None:
        group = parser.add_argument_group(f"options of --method {method}")
        _add_fields(group, registry.get(method).config)
    else:
        for spec in registry.REGISTRY.values():
            _add_fields(parser, spec.config, given_only=True)
        parser.epilog = "Pass --method M (with --help) for the options of method M."
    parser.add_argument(
        "--expert",
        choices=tuple(EXPERT_ENTRY_POINTS),
        default=None,
        help="the expert that labels and takes over: path (A* + pure pursuit, "
        f"{EXPERT_ENTRY_POINTS['path']}) | field (cost-to-go field, "
        f"{EXPERT_ENTRY_POINTS['field']}); sets --expert-entry-point (default: field)",
    )
    parser.add_argument(
        "--import",
        dest="imports",
        action="append",
        default=[],
        metavar="MODULE",
        help="import MODULE first (a module registering its own learner), repeatable",
    )
    parser.add_argument(
        "--resume", action="store_true", help="continue the run in --out from its last checkpoint"
    )


def config_from_args(ns: argparse.Namespace) -> TrainConfig:
    """Build a :class:`TrainConfig` from arguments added by :func:`add_train_arguments`.

    ``--expert KIND`` sets ``expert_entry_point`` to ``EXPERT_ENTRY_POINTS[KIND]``;
    given beside an ``--expert-entry-point`` that names another expert, it is a ConfigError.
    """
    method = getattr(ns, "method", DEFAULT_METHOD)
    known = set(COMMON_FIELDS) | {f.name for f in dataclasses.fields(EnvOverrides)}
    for spec in registry.REGISTRY.values():
        known |= {f.name for f in dataclasses.fields(spec.config)}
    values = {n: v for n, v in vars(ns).items() if n in known and n != "method"}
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
    for key, value in values.items():
        if isinstance(value, list):
            values[key] = tuple(value)
    return TrainConfig(method, **values)


def _default(name: str) -> Any:
    """:class:`TrainConfig`'s default for common field ``name``."""
    return _field_default(TrainConfig.__dataclass_fields__[name])
