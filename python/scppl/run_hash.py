"""The run hash: which directory a training run lives in (``ppl-s0-L4-<hash>``).

:func:`config_hash` is the first 10 hex digits of the SHA-256 of the run's ``scppl train``
argv, its config and the defaults of :class:`~scppl.config.EnvConfig`, so a changed default
(of a config or of the env) makes a new run instead of reusing a stale one, and a rerun
finds the runs that already finished.

What of the config counts: exactly its fields — the common ones, the env overrides and the
method's own (:class:`~scppl.train_config.TrainConfig`) — under one rule for legacy hashes,
so that every committed run keeps its directory:

    **A config hashes as its legacy flat view**: the fields of :data:`LEGACY_FIELDS` (the
    flat ``TrainConfig`` that every run up to commit 1fa32b9 was hashed from) at the
    config's values, or at their 1fa32b9 defaults where its method has no such field; and
    every other field (``demos``, each field added to a method since, e.g. the baselines'
    hyper-parameters) only where it is not at its default, as a run made before the field
    existed had it. The route scale counts as the scale the run drives, except at
    :data:`~scppl.routes.LEGACY_ROUTE_SCALE` (the scale before there were scales).
    :data:`HASH_IGNORED` fields and values naming ``@OUT@`` never count.

So the hash is the 1fa32b9 formula, frozen, applied to the legacy view; a run of a new
method (or one with a new option set) hashes its new fields, and one at today's defaults
hashes as it always did (``tests/test_run_hash.py`` finds every committed run by it).
"""

from __future__ import annotations

import dataclasses
import hashlib
import json
from collections.abc import Sequence
from typing import Any

from scppl import config as env_config
from scppl.routes import LEGACY_ROUTE_SCALE

HASH_IGNORED = frozenset({"out", "progress", "tensorboard"})
"""Config fields that do not change what a run learns (left out of the hash)."""

LEGACY_FIELDS: dict[str, Any] = {
    "method": "sc-ppl",
    "steps": 20000,
    "seed": 0,
    "out": None,
    "L": 2,
    "beta": 0.1,
    "pref_weight": 1.0,
    "batch_size": 64,
    "lr": 0.0003,
    "update_every": 50,
    "grad_steps": 8,
    "checkpoint_every": 5000,
    "log_every": 100,
    "ensemble_size": 3,
    "tau": 0.3,
    "chi": 0.1,
    "pref_objective": "reference",
    "pref_bias": 0.5,
    "pairs": "reference",
    "bc_weight": 1.0,
    "pair_ablation": "none",
    "takeover": "reference",
    "lookahead": 5,
    "latch_steps": 5,
    "predict_steps": 20,
    "decide_every": 10,
    "max_tilt_deg": 30.0,
    "corridor_m": 1.5,
    "min_progress_mps": 0.1,
    "train_terrain_seeds": [0, 1, 2, 3, 4, 5, 6, 7],
    "train_route_seeds": [0, 1, 2, 3],
    "difficulty": None,
    "max_episode_steps": None,
    "route_scale": None,
    "lidar_encoder": "conv",
    "device": "cpu",
    "num_threads": 1,
    "inference_threads": 1,
    "progress": True,
    "tensorboard": False,
    "env_entry_point": "scppl:TerrainNavEnv",
    "expert_entry_point": "scppl.expert:FieldExpert",
}
"""The flat ``TrainConfig`` of commit 1fa32b9 (every method's fields in one), with its
defaults; frozen: it defines the legacy view, not today's defaults. (Its ``demos`` field,
added after runs had been hashed, was already counted only when set.)"""


def _flatten(obj: Any) -> tuple[dict[str, Any], dict[str, Any]]:
    """``(values, defaults)`` of a dataclass's fields, nested dataclasses flattened in."""
    values: dict[str, Any] = {}
    defaults: dict[str, Any] = {}
    for f in dataclasses.fields(obj):
        value = getattr(obj, f.name)
        if dataclasses.is_dataclass(value) and not isinstance(value, type):
            v, d = _flatten(value)
            values.update(v)
            defaults.update(d)
            continue
        values[f.name] = value
        if f.default is not dataclasses.MISSING:
            defaults[f.name] = f.default
        elif f.default_factory is not dataclasses.MISSING:
            defaults[f.name] = f.default_factory()
    return values, defaults


def legacy_view(config: Any) -> dict[str, Any]:
    """The fields of ``config`` that count in its hash (see the module notes), before the
    route-scale rule."""
    values, defaults = _flatten(config)
    view = {k: values.get(k, v) for k, v in LEGACY_FIELDS.items()}
    _missing = object()
    view.update(
        {
            k: v
            for k, v in values.items()
            if k not in LEGACY_FIELDS and v != defaults.get(k, _missing)
        }
    )
    return {k: v for k, v in view.items() if k not in HASH_IGNORED and "@OUT@" not in str(v)}


def config_hash(argv: Sequence[str], config: Any = None, route_scale: str | None = None) -> str:
    """First 10 hex digits of the SHA-256 of the argv, the config's legacy view and the env
    defaults (see the module notes); the route scale counts as the scale the run drives (its
    own, else ``route_scale``, else the env default), except at LEGACY_ROUTE_SCALE."""
    fields: Any = None
    if dataclasses.is_dataclass(config) and not isinstance(config, type):
        fields = legacy_view(config)
    # The env's defaults shape every run too (a training config leaves most at None).
    env_defaults = dataclasses.asdict(env_config.EnvConfig())
    scale = (fields or {}).get("route_scale") or route_scale or env_defaults["route_scale"]
    for d in (fields, env_defaults):
        if d is not None:
            d.pop("route_scale", None)
            if scale != LEGACY_ROUTE_SCALE:
                d["route_scale"] = scale
    blob = json.dumps(
        {"argv": list(argv), "config": fields, "env": env_defaults}, sort_keys=True, default=str
    )
    return hashlib.sha256(blob.encode()).hexdigest()[:10]
