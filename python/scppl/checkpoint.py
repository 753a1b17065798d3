"""Checkpoints as weights and plain data only (docs/architecture.md): safetensors + JSON.

A checkpoint is a pair ``NAME.safetensors`` (named tensors) + ``NAME.json`` (plain data).
Loading parses those two formats and nothing else, so it can never execute code from the
files — a pickle renamed to ``.safetensors`` is rejected by the safetensors parser (every
failure raises :class:`scppl.CheckpointError`).

Run directory layout written by :mod:`scppl.train`::

    runs/NAME/policy.safetensors + policy.json   deployable weights + architecture spec
    runs/NAME/checkpoint.safetensors + .json     full training state for ``resume``
    runs/NAME/config.json, metrics.csv, summary.json
"""

from __future__ import annotations

import json
import os
from pathlib import Path
from typing import Any

import torch
from safetensors import SafetensorError
from safetensors.torch import load_file, save_file
from torch import nn

from scppl.errors import CheckpointError
from scppl.policy import PolicyActor, build_policy, policy_spec

FORMAT_VERSION = 1
"""Bumped whenever the on-disk layout changes incompatibly."""
POLICY_NAME = "policy"
"""Stem of the deployable policy files in a run directory."""


def _atomic_write(path: Path, write: Any) -> None:
    tmp = path.with_name(path.name + ".tmp")
    write(tmp)
    os.replace(tmp, path)


def save(
    directory: str | Path, name: str, tensors: dict[str, torch.Tensor], meta: dict[str, Any]
) -> None:
    """Atomically write ``name.safetensors`` and ``name.json`` (tensors first, JSON last)."""
    d = Path(directory)
    d.mkdir(parents=True, exist_ok=True)
    flat = {k: v.detach().cpu().contiguous() for k, v in tensors.items()}
    _atomic_write(d / f"{name}.safetensors", lambda p: save_file(flat, str(p)))
    doc = {"format_version": FORMAT_VERSION, **meta}
    _atomic_write(d / f"{name}.json", lambda p: p.write_text(json.dumps(doc, indent=1)))


def load(directory: str | Path, name: str) -> tuple[dict[str, torch.Tensor], dict[str, Any]]:
    """Read a pair written by :func:`save`; raises :class:`CheckpointError` on anything else."""
    d = Path(directory)
    st, js = d / f"{name}.safetensors", d / f"{name}.json"
    if not st.is_file() or not js.is_file():
        raise CheckpointError(f"no checkpoint {name!r} in {d} (need {st.name} and {js.name})")
    try:
        tensors = load_file(str(st), device="cpu")
    except (SafetensorError, OSError, ValueError) as e:
        raise CheckpointError(f"{st} is not a valid safetensors file: {e}") from e
    try:
        meta = json.loads(js.read_text())
    except (json.JSONDecodeError, UnicodeDecodeError) as e:
        raise CheckpointError(f"{js} is not valid JSON: {e}") from e
    if not isinstance(meta, dict) or meta.get("format_version") != FORMAT_VERSION:
        raise CheckpointError(f"{js}: unsupported format_version {meta.get('format_version')!r}")
    return tensors, meta


def exists(directory: str | Path, name: str) -> bool:
    """True when both files of checkpoint ``name`` exist in ``directory``."""
    d = Path(directory)
    return (d / f"{name}.safetensors").is_file() and (d / f"{name}.json").is_file()


def save_policy(
    run_dir: str | Path, module: nn.Module, extra: dict[str, Any] | None = None
) -> None:
    """Write the deployable policy (weights + architecture spec) into ``run_dir``."""
    save(
        run_dir,
        POLICY_NAME,
        dict(module.state_dict()),
        {"spec": policy_spec(module), **(extra or {})},
    )


def load_policy(run_dir: str | Path, device: str | torch.device = "cpu") -> PolicyActor:
    """Load a trained run: an object with ``act(obs) -> np.ndarray`` (single (2,) or batched).

    Reads only ``policy.safetensors`` and ``policy.json`` (no pickle, no code execution).
    """
    tensors, meta = load(run_dir, POLICY_NAME)
    try:
        module = build_policy(meta["spec"])
        module.load_state_dict(tensors, strict=True)
    except (KeyError, TypeError, ValueError, RuntimeError) as e:
        raise CheckpointError(f"{run_dir}: policy weights do not match their spec: {e}") from e
    return PolicyActor(module, device, meta={k: v for k, v in meta.items() if k != "spec"})
