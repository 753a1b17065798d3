"""``scppl teleop``'s options and what runs them (the CLI imports this module; pygame and
Minari load only when the command runs)."""

from __future__ import annotations

import argparse
import os

from scppl.errors import ConfigError


def run(ns: argparse.Namespace) -> int:
    """``scppl teleop``: build the session from the options, drive it, print a summary."""
    if ns.headless:
        os.environ.setdefault("SDL_VIDEODRIVER", "dummy")
    try:
        from scppl.teleop.config import TeleopConfig
        from scppl.teleop.input import make_input
        from scppl.teleop.session import TeleopSession
    except ImportError as err:
        raise ConfigError(
            f"scppl teleop needs pygame and minari (pip install 'scppl[teleop]'): {err}"
        ) from None
    config = TeleopConfig(
        mode="supervise" if ns.supervise else "drive",
        method=ns.method,
        terrain_seed=ns.terrain_seed,
        route_seed=ns.route_seed,
        difficulty=ns.difficulty,
        max_steps=ns.max_steps,
        episodes=ns.episodes,
        steps=ns.steps,
        seed=ns.seed,
        horizon=ns.horizon,
        L=ns.L,
        policy=ns.policy,
        out=ns.out,
        dataset_id=ns.dataset_id,
        datasets_path=ns.datasets_path,
        show_expert=ns.show_expert,
        map_span_m=ns.map_span,
    )
    source = make_input(ns.input)  # before the window opens: a missing gamepad fails fast
    summary = TeleopSession(config, source).run()
    print(
        f"{summary['steps']} steps, {summary['takeover_steps']} taken over; "
        f"dataset {summary['dataset_id']} at {summary['dataset_path']}"
    )
    return 0


def add_arguments(p: argparse.ArgumentParser) -> None:
    """``scppl teleop``'s options."""
    mode = p.add_mutually_exclusive_group(required=True)
    mode.add_argument("--drive", action="store_true", help="you drive; every step is a demo")
    mode.add_argument(
        "--supervise", action="store_true", help="a learner drives; hold SPACE to take over"
    )
    p.add_argument(
        "--method",
        default=None,
        help="--supervise: the learner that drives and trains between episodes (one a "
        "person can supervise: hg-dagger, ppl, sc-ppl and any other registered as such)",
    )
    p.add_argument("--input", choices=("keyboard", "joystick"), default="keyboard")
    p.add_argument("--terrain-seed", type=int, default=0)
    p.add_argument("--route-seed", type=int, default=0)
    p.add_argument("--difficulty", type=float, default=None, help="terrain difficulty")
    p.add_argument("--max-steps", type=int, default=None, help="episode step limit")
    p.add_argument("--episodes", type=int, default=1, help="episodes to drive (1)")
    p.add_argument("--steps", type=int, default=20000, help="control steps at most (20000)")
    p.add_argument("--seed", type=int, default=0)
    p.add_argument("--horizon", type=int, default=5, help="H, predicted rollout steps (5)")
    p.add_argument("--L", type=int, default=2, help="PPL/SC-PPL preference horizon (2)")
    p.add_argument(
        "--policy",
        default=None,
        help="run directory: the novice (--drive) or the learner's initial weights",
    )
    p.add_argument("--out", default=None, help="--supervise: where the trained policy goes")
    p.add_argument(
        "--dataset-id",
        default=None,
        help="Minari id [namespace/]name-vN (default scppl/teleop-MODE-v0, next free version)",
    )
    p.add_argument(
        "--datasets-path", default=None, help="Minari datasets root (MINARI_DATASETS_PATH)"
    )
    p.add_argument("--show-expert", action="store_true", help="draw the expert's rollout too")
    p.add_argument("--map-span", type=float, default=16.0, help="metres across the map (16)")
    p.add_argument("--headless", action="store_true", help="SDL's dummy video driver (no window)")
    p.set_defaults(func=run)
