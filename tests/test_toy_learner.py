"""A new learner is one module: a toy one, written to a file of its own (config, class and
registry entry), is trained for 50 steps by ``scppl train --import MODULE --method toy``."""

from __future__ import annotations

import json
import os
import subprocess
import sys
import textwrap
from pathlib import Path

from fake_env import FAST_TRAIN_ARGS

REPO = Path(__file__).resolve().parents[1]
TESTS_DIR = Path(__file__).resolve().parent

TOY = '''
"""A toy learner: the expert drives; BC on what it did, every label scaled by ``gain``."""

from dataclasses import dataclass

from scppl.algorithms.base import Decision, DemoLearner, learner_kwargs
from scppl.algorithms.registry import MethodConfig, MethodSpec, option, register


@dataclass
class ToyConfig(MethodConfig):
    gain: float = option(1.0, "toy: scale of the stored expert labels")


class Toy(DemoLearner):
    name = "toy"

    def __init__(self, *, gain, **common):
        super().__init__(**common)
        self.gain = gain

    def act(self, ctx):
        return Decision(action=ctx.expert_action, expert_in_control=True, reason="toy")

    def record(self, ctx, decision):
        self.demos.add_demo(ctx.obs, self.gain * ctx.expert_action)


def build(config, rng):
    return Toy(gain=config.learner.gain, **learner_kwargs(config, rng))


register(MethodSpec("toy", "Toy", "#123456", ToyConfig, build, human_in_the_loop=False,
                    keeps_dh=True))
'''


def _run(tmp_path: Path, *args: str) -> subprocess.CompletedProcess:
    env = dict(os.environ)
    env["PYTHONPATH"] = os.pathsep.join([str(tmp_path), str(TESTS_DIR), env.get("PYTHONPATH", "")])
    return subprocess.run(
        [sys.executable, "-m", "scppl.cli", "train", "--import", "toy_learner", *args],
        cwd=REPO, env=env, capture_output=True, text=True, timeout=300,
    )  # fmt: skip


def test_a_toy_learner_from_one_module_trains_50_steps_through_the_cli(tmp_path: Path) -> None:
    (tmp_path / "toy_learner.py").write_text(textwrap.dedent(TOY))
    help_text = _run(tmp_path, "--method", "toy", "--help").stdout
    assert "--gain" in help_text and "--pref-horizon" not in help_text  # its own options only
    out = tmp_path / "run"
    fast = FAST_TRAIN_ARGS
    proc = _run(
        tmp_path,
        *("--method", "toy", "--gain", "0.5", "--steps", "50", "--seed", "0"),
        *("--batch-size", "8", "--grad-steps", "2", "--update-every", "25", "--log-every", "25"),
        *("--max-episode-steps", "40", "--no-progress", "--out", str(out)),
        *("--env-entry-point", fast["env_entry_point"]),
        *("--expert-entry-point", fast["expert_entry_point"]),
        *("--train-terrain-seeds", "0", "--train-route-seeds", "0"),
    )
    assert proc.returncode == 0, proc.stderr[-3000:]
    summary = json.loads((out / "summary.json").read_text())
    assert summary["method"] == "toy" and summary["total_steps"] == 50
    assert summary["expert_data_percentage"] == 100.0
    config = json.loads((out / "config.json").read_text())
    assert config["gain"] == 0.5 and "L" not in config
    # ... and a keyword the toy does not have is refused, naming it.
    bad = _run(tmp_path, "--method", "toy", "--L", "3", "--out", str(tmp_path / "bad"))
    assert bad.returncode != 0 and "--L" in bad.stderr
