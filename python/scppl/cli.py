"""The ``scppl`` command line: ``train``, ``evaluate``, ``reproduce`` and ``record``.

Heavy modules (torch, the simulator) are imported only by the subcommand that
needs them, so ``scppl --help`` is instant.
"""

from __future__ import annotations

import argparse
import sys
from collections.abc import Sequence
from pathlib import Path


def _train(ns: argparse.Namespace) -> int:
    from scppl import train

    summary = train.train(train.config_from_args(ns), resume=bool(getattr(ns, "resume", False)))
    print(summary)
    return 0


def _evaluate(ns: argparse.Namespace) -> int:
    from scppl.evaluate import AgentSpec, evaluate_run
    from scppl.heldout import heldout_routes

    routes = (
        heldout_routes(ns.terrain_seeds, ns.routes_per_seed or 5)
        if (ns.terrain_seeds or ns.routes_per_seed)
        else heldout_routes()
    )
    spec = AgentSpec.parse(ns.policy) if ns.policy else None
    if ns.run is None and spec is None:
        raise SystemExit("scppl evaluate: give --run runs/NAME or --policy expert|random")
    run_dir = ns.run or Path("runs") / (ns.policy or "eval")
    evaluate_run(
        run_dir,
        routes=routes,
        episodes=ns.episodes,
        workers=ns.workers,
        max_steps=ns.max_steps,
        spec=spec,
        out_dir=ns.out,
    )
    print(f"wrote {(ns.out or run_dir) / 'eval.json'}")
    return 0


def _reproduce(ns: argparse.Namespace) -> int:
    from scppl.reproduce import reproduce, setting_from_args

    result = reproduce(setting_from_args(ns))
    print(f"wrote {ns.out} in {result['setting']['wall_time_s']:.0f}s")
    return 0


def _record(ns: argparse.Namespace) -> int:
    from scppl.evaluate import AgentSpec
    from scppl.heldout import EvalRoute
    from scppl.viz import PredictiveMonitor, record_episode

    spec = AgentSpec.parse(ns.policy)
    monitor = PredictiveMonitor.from_run(spec.run_dir) if ns.predict else None
    trace = record_episode(
        spec.build(),
        EvalRoute(ns.terrain_seed, ns.route_seed),
        ns.out,
        monitor=monitor,
        takeover=ns.takeover,
        max_steps=ns.max_steps,
    )
    print(
        f"wrote {ns.out}: {len(trace.actions)} steps, {trace.final_event}, "
        f"{trace.goalpoints_reached}/{trace.num_goalpoints} goalpoints"
    )
    return 0


def build_parser(with_train: bool = True) -> argparse.ArgumentParser:
    """The ``scppl`` parser with its four subcommands.

    Args:
        with_train: attach ``scppl.train``'s own options (imports torch); without
            it ``train`` is listed but not parseable.
    """
    parser = argparse.ArgumentParser(
        prog="scppl", description="SC-PPL on uneven terrain: train, evaluate, reproduce, record."
    )
    sub = parser.add_subparsers(dest="command", required=True)

    p = sub.add_parser("train", help="train one method (see scppl train --help)")
    if not with_train:
        p.set_defaults(func=lambda ns: 0)
    else:
        _add_train(p)

    p = sub.add_parser("evaluate", help="evaluate a run on the held-out routes")
    p.add_argument("--run", type=Path, default=None, help="run directory, e.g. runs/NAME")
    p.add_argument("--policy", default=None, help="evaluate 'expert' or 'random' instead")
    p.add_argument("--episodes", type=int, default=None, help="first N routes only")
    p.add_argument(
        "--terrain-seeds",
        type=int,
        nargs="+",
        default=None,
        help="evaluate on these terrains instead of the held-out ones",
    )
    p.add_argument("--routes-per-seed", type=int, default=None, help="routes per terrain (5)")
    p.add_argument("--workers", type=int, default=2, help="parallel episode processes")
    p.add_argument("--max-steps", type=int, default=None, help="episode step limit")
    p.add_argument("--out", type=Path, default=None, help="output directory (the run's)")
    p.set_defaults(func=_evaluate)

    from scppl.reproduce import add_arguments

    p = sub.add_parser("reproduce", help="train + evaluate all methods, write tables/figures")
    add_arguments(p)
    p.set_defaults(func=_reproduce)

    p = sub.add_parser("record", help="write one episode to a rerun .rrd file")
    p.add_argument("--terrain-seed", type=int, default=0)
    p.add_argument("--route-seed", type=int, default=0)
    p.add_argument("--policy", default="expert", help="expert | random | a run directory")
    p.add_argument("--out", type=Path, default=Path("episode.rrd"))
    p.add_argument(
        "--predict",
        action="store_true",
        help="log predicted rollouts and mark where the takeover rule fires",
    )
    p.add_argument(
        "--takeover",
        action="store_true",
        help="with --predict: the expert drives whenever the rule fires",
    )
    p.add_argument("--max-steps", type=int, default=None)
    p.set_defaults(func=_record)
    return parser


def _add_train(p: argparse.ArgumentParser) -> None:
    try:
        from scppl.train import add_train_arguments
    except ImportError as err:  # the learners are not installed: say so when used
        p.set_defaults(func=lambda ns, err=err: _missing("train", err))
        return
    add_train_arguments(p)
    if "--resume" not in p._option_string_actions:
        p.add_argument("--resume", action="store_true", help="continue an interrupted run")
    p.set_defaults(func=_train)


def _missing(command: str, err: Exception) -> int:
    print(f"scppl {command}: unavailable ({err})", file=sys.stderr)
    return 2


def main(argv: Sequence[str] | None = None) -> int:
    """Entry point of the ``scppl`` console script."""
    argv = list(sys.argv[1:] if argv is None else argv)
    ns = build_parser(with_train=bool(argv) and argv[0] == "train").parse_args(argv)
    return int(ns.func(ns) or 0)


if __name__ == "__main__":
    sys.exit(main())
