"""The ``scppl`` command line: ``train``, ``evaluate``, ``diagnose``, ``reproduce``,
``benchmark``, ``record``, ``teleop``.

Heavy modules (torch, the simulator) are imported only by the subcommand that
needs them, so ``scppl --help`` is instant.

Expected errors — a bad argument value, a missing or corrupt run directory, a failed
evaluation worker (the :class:`scppl.ScpplError` family, :class:`FileNotFoundError`
and :class:`ValueError`) — print one line, ``scppl: error: <message>``, on stderr and
exit with status 2; ``scppl --debug <command> …`` lets them through, with a traceback.
"""

from __future__ import annotations

import argparse
import sys
from collections.abc import Sequence
from pathlib import Path
from typing import TYPE_CHECKING

from scppl.errors import CheckpointError, ConfigError, ScpplError
from scppl.expert.expert import DEFAULT_EXPERT, EXPERT_KINDS
from scppl.teleop import cli as teleop_cli

if TYPE_CHECKING:
    from scppl.heldout import EvalRoute
    from scppl.rollout import AgentSpec

EXIT_USAGE = 2
"""Exit status of an expected error (argparse's own, for a bad command line)."""
POLICY_FILES = ("policy.safetensors", "policy.json")
"""A run's deployable policy (``scppl.checkpoint.POLICY_NAME``; that module loads torch)."""


def _train(ns: argparse.Namespace) -> int:
    from scppl import train

    summary = train.train(train.config_from_args(ns), resume=bool(getattr(ns, "resume", False)))
    print(summary)
    return 0


def _evaluate(ns: argparse.Namespace) -> int:
    from scppl import evaluate

    spec = _policy_spec(ns.policy, ns.speed)
    routes = _route_set(ns)
    if ns.run is None and spec is None:
        raise ConfigError("evaluate: give --run runs/NAME or --policy expert|random|blind")
    if spec is None:
        _check_run_dir(ns.run)
    name = f"blind-v{spec.speed}" if spec is not None and spec.kind == "blind" else ns.policy
    run_dir = ns.run or Path("runs") / (name or "eval")
    evaluate.evaluate_run(
        run_dir,
        routes=routes,
        episodes=ns.episodes,
        workers=ns.workers,
        batch=ns.batch,
        diagnostics=ns.diagnostics,
        backend=evaluate.Backend(expert=ns.expert),
        max_steps=ns.max_steps,
        progress=sys.stderr.isatty(),  # no bar in a log: stderr stays for errors
        spec=spec,
        out_dir=ns.out,
    )
    print(f"wrote {(ns.out or run_dir) / 'eval.json'}")
    return 0


def _route_set(ns: argparse.Namespace, split: str | None = None) -> list[EvalRoute]:
    """The routes that ``--terrain-seeds``/``--routes-per-seed``/``--route-scale`` name:
    ``--terrain-seeds`` (or, without a ``split``, the held-out terrains) × route seeds
    ``0 … N-1`` (N = 5 by default); else the ``split``'s routes (``scppl benchmark``'s)."""
    from scppl.heldout import heldout_routes

    if ns.terrain_seeds is not None or split is None:
        return heldout_routes(ns.terrain_seeds, ns.routes_per_seed or 5, ns.route_scale)
    if ns.routes_per_seed is not None:
        raise ConfigError("--routes-per-seed needs --terrain-seeds (or use --split)")
    from scppl.benchmark import split_routes

    return split_routes(split, ns.route_scale)


def _diagnose(ns: argparse.Namespace) -> int:
    from scppl.diagnose import diagnose, parse_experts, parse_ks, write
    from scppl.rollout import AgentSpec

    ks, experts = parse_ks(ns.k), parse_experts(ns.expert)  # before anything loads
    spec = _policy_spec(ns.policy, None)
    if ns.run is None and spec is None:
        raise ConfigError("diagnose: give --run runs/NAME or --policy expert|random|blind")
    if spec is None:
        if not ns.run.is_dir():
            raise ConfigError(f"--run {ns.run}: no such run directory")
        _check_run_dir(ns.run)
        spec = AgentSpec(kind="run", run_dir=str(ns.run))
    routes = _route_set(ns, ns.split)
    label = ns.split if ns.terrain_seeds is None else "chosen"
    if ns.episodes is not None:
        if not 0 < ns.episodes <= len(routes):
            raise ConfigError(f"--episodes must be in 1..{len(routes)}, got {ns.episodes}")
        routes = routes[: ns.episodes]
    name = Path(spec.run_dir).name if spec.run_dir else spec.kind
    out = ns.out or Path("runs") / "diagnose" / name
    result = diagnose(
        spec,
        routes,
        ks=ks,
        experts=experts,
        max_steps=ns.max_steps,
        workers=ns.workers,
        progress=sys.stderr.isatty(),
        route_set=label,
        command=getattr(ns, "command_line", None),
    )
    md = write(out, result)
    print(md.read_text())
    print(f"wrote {out / 'diagnose.json'} and {md}")
    return 0


def _policy_spec(policy: str | None, speed: float | None) -> AgentSpec | None:
    """The ``--policy`` agent's spec (``None`` without one); ``--speed`` is the blind agent's."""
    from scppl.rollout import BLIND_DEFAULT_SPEED, AgentSpec, check_blind_speed

    if speed is not None and policy != "blind":
        raise ConfigError(f"--speed is for --policy blind only, not --policy {policy or '(none)'}")
    if policy == "blind":
        speed = check_blind_speed(BLIND_DEFAULT_SPEED if speed is None else speed, "--speed")
        return AgentSpec(kind="blind", speed=speed)
    return None if policy is None else AgentSpec.parse(policy)


def _check_run_dir(run: Path) -> None:
    """Fail before any worker starts when ``--run`` names no trained run."""
    if not run.is_dir():
        raise CheckpointError(f"--run {run}: no such run directory")
    missing = [name for name in POLICY_FILES if not (run / name).is_file()]
    if missing:
        raise CheckpointError(
            f"--run {run}: no trained policy ({', '.join(str(run / m) for m in missing)} missing)"
        )


def _reproduce(ns: argparse.Namespace) -> int:
    from scppl.reproduce import reproduce, setting_from_args

    result = reproduce(setting_from_args(ns))
    study = result["setting"]["study"]
    table = Path(ns.out) / ("table1.md" if study is None else f"{study}.md")
    if table.exists():
        print("\n" + table.read_text())
    print(f"wrote {ns.out} in {result['setting']['wall_time_s']:.0f}s")
    return 0


def _benchmark(ns: argparse.Namespace) -> int:
    from scppl.benchmark import measure, routes_figure, split_routes

    result = measure(
        ns.out,
        splits=ns.splits,
        scale=ns.route_scale,
        workers=ns.workers,
        progress=sys.stderr.isatty(),
    )
    if not ns.no_figure:
        speed = result["blind_speed"] or 1.0
        shown = split_routes("validation", ns.route_scale)[:3]
        path = routes_figure(Path(ns.out) / "fig_routes.png", shown, speed=speed)
        print(f"wrote {path}")
    print((Path(ns.out) / "benchmark.md").read_text())
    return 0


def _showcase(ns: argparse.Namespace) -> int:
    from scppl.showcase import showcase

    print(showcase(ns.results, routes=ns.routes, workers=ns.workers))
    return 0


def _record(ns: argparse.Namespace) -> int:
    from scppl.heldout import EvalRoute
    from scppl.rollout import AgentSpec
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


def build_parser(
    with_train: bool = True, with_reproduce: bool = True, train_argv: Sequence[str] = ()
) -> argparse.ArgumentParser:
    """The ``scppl`` parser with its subcommands.

    Args:
        with_train: attach ``scppl.train``'s own options (imports torch); without
            it ``train`` is listed but not parseable.
        with_reproduce: attach ``scppl reproduce``'s options (they list the learners, which
            imports torch); without it ``reproduce`` is listed but not parseable.
        train_argv: the ``train`` arguments (their ``--import`` and ``--method``).
    """
    parser = argparse.ArgumentParser(
        prog="scppl", description="SC-PPL on uneven terrain: train, evaluate, reproduce, record."
    )
    parser.add_argument(
        "--debug",
        action="store_true",
        help="show the traceback of an error instead of a one-line message",
    )
    sub = parser.add_subparsers(dest="command", required=True)

    p = sub.add_parser("train", help="train one method (see scppl train --help)")
    if not with_train:
        p.set_defaults(func=lambda ns: 0)
    else:
        _add_train(p, train_argv)

    p = sub.add_parser("evaluate", help="evaluate a run on the held-out routes")
    p.add_argument("--run", type=Path, default=None, help="run directory, e.g. runs/NAME")
    p.add_argument("--policy", default=None, help="evaluate 'expert', 'random' or 'blind' instead")
    p.add_argument(
        "--speed",
        type=float,
        default=None,
        help="--policy blind: its forward speed in (0, 2] m/s (1.0)",
    )
    _add_route_arguments(p, "the held-out ones")
    p.add_argument(
        "--expert",
        choices=EXPERT_KINDS,
        default=DEFAULT_EXPERT,
        help="the expert that drives --policy expert; its planned path is also every "
        "evaluation's cross-track-error reference: field (cost-to-go field) | path "
        f"(A* + pure pursuit; the committed studies') (default: {DEFAULT_EXPERT})",
    )
    p.add_argument("--workers", type=int, default=2, help="parallel episode processes")
    p.add_argument(
        "--batch",
        type=int,
        default=16,
        help="routes each worker drives at once over the vector sim, one batched policy "
        "forward a step; 1 = one route at a time, as before batching (default: 16)",
    )
    p.add_argument(
        "--diagnostics",
        action="store_true",
        help="--run only: also the open-loop fit on the expert's states (training and "
        "validation routes) and success on the run's own training routes",
    )
    p.add_argument("--max-steps", type=int, default=None, help="episode step limit")
    p.add_argument("--out", type=Path, default=None, help="output directory (the run's)")
    p.set_defaults(func=_evaluate)

    p = sub.add_parser(
        "diagnose", help="from each of a policy's failures, can the expert drive on?"
    )
    p.add_argument("--run", type=Path, default=None, help="run directory, e.g. runs/NAME")
    p.add_argument("--policy", default=None, help="diagnose 'expert', 'random' or 'blind' instead")
    p.add_argument(
        "--split",
        choices=("train", "validation", "heldout"),
        default="validation",
        help="route split of the benchmark (default: validation; --terrain-seeds overrides)",
    )
    _add_route_arguments(p, "the split's")
    p.add_argument(
        "--k",
        default="5,20,50",
        help="restore the state this many control steps before the failing step, "
        "comma-separated positive integers (default: 5,20,50)",
    )
    p.add_argument(
        "--expert",
        default="path,field",
        help="experts that drive on, comma-separated: path | field (default: path,field)",
    )
    p.add_argument("--workers", type=int, default=2, help="parallel episode processes")
    p.add_argument(
        "--max-steps",
        type=int,
        default=None,
        help="step budget of the policy and of every expert drive (default: the route's limit)",
    )
    p.add_argument("--out", type=Path, default=None, help="output directory (runs/diagnose/NAME)")
    p.set_defaults(func=_diagnose)

    p = sub.add_parser("reproduce", help="train + evaluate all methods, write tables/figures")
    if with_reproduce:
        from scppl.reproduce import add_arguments

        add_arguments(p)
        p.set_defaults(func=_reproduce)

    p = sub.add_parser(
        "benchmark", help="the expert and the blind rule on every route split, and a figure"
    )
    p.add_argument("--out", type=Path, default=Path("results/benchmark"), help="output directory")
    p.add_argument(
        "--splits",
        nargs="+",
        choices=("train", "validation", "heldout"),
        default=["train", "validation", "heldout"],
    )
    p.add_argument(
        "--route-scale",
        choices=("blocked", "study", "long"),
        default="blocked",
        help="route preset to measure (blocked: the perception benchmark)",
    )
    p.add_argument("--workers", type=int, default=2, help="parallel episode processes")
    p.add_argument("--no-figure", action="store_true", help="skip fig_routes.png")
    p.set_defaults(func=_benchmark)

    p = sub.add_parser("showcase", help="the committed study's policies on a few held-out routes")
    p.add_argument("--results", type=Path, default=Path("results/full"))
    p.add_argument("--routes", type=int, default=2, help="first N held-out routes")
    p.add_argument("--workers", type=int, default=2, help="parallel episode processes")
    p.set_defaults(func=_showcase)

    p = sub.add_parser("record", help="write one episode to a rerun .rrd file")
    p.add_argument("--terrain-seed", type=int, default=0)
    p.add_argument("--route-seed", type=int, default=0)
    p.add_argument("--policy", default="expert", help="expert | random | blind | a run directory")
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

    p = sub.add_parser("teleop", help="drive, or supervise a learner, in a window (pygame)")
    teleop_cli.add_arguments(p)
    return parser


def _add_route_arguments(p: argparse.ArgumentParser, instead_of: str) -> None:
    """``--episodes``, ``--terrain-seeds``, ``--routes-per-seed``, ``--route-scale``."""
    p.add_argument("--episodes", type=int, default=None, help="first N routes only")
    p.add_argument(
        "--terrain-seeds",
        type=int,
        nargs="+",
        default=None,
        help=f"drive on these terrains instead of {instead_of}",
    )
    p.add_argument("--routes-per-seed", type=int, default=None, help="routes per terrain (5)")
    p.add_argument(
        "--route-scale",
        choices=("blocked", "study", "long"),
        default="blocked",
        help="route preset: blocked (the perception benchmark: walls across every leg, "
        "45–55 m expert paths) | study (the earlier default, bare terrain) | long (~90 m)",
    )


def _add_train(p: argparse.ArgumentParser, argv: Sequence[str] = ()) -> None:
    try:
        from scppl.train import add_train_arguments
    except ImportError as err:  # the learners are not installed: say so when used
        p.set_defaults(func=lambda ns, err=err: _missing("train", err))
        return
    add_train_arguments(p, argv=argv)
    if "--resume" not in p._option_string_actions:
        p.add_argument("--resume", action="store_true", help="continue an interrupted run")
    p.set_defaults(func=_train)


def _missing(command: str, err: Exception) -> int:
    print(f"scppl {command}: unavailable ({err})", file=sys.stderr)
    return 2


def main(argv: Sequence[str] | None = None) -> int:
    """Entry point of the ``scppl`` console script.

    Returns the exit status: that of the subcommand, or :data:`EXIT_USAGE` after
    printing ``scppl: error: <message>`` for an expected error (see the module notes).
    """
    argv = list(sys.argv[1:] if argv is None else argv)
    command = next((a for a in argv if not a.startswith("-")), None)  # after --debug
    parser = build_parser(
        with_train=command == "train",
        with_reproduce=command == "reproduce",
        train_argv=argv[argv.index(command) + 1 :] if command == "train" else (),
    )
    ns = parser.parse_args(argv)
    ns.command_line = " ".join(["scppl", *argv])  # for provenance notes
    try:
        return int(ns.func(ns) or 0)
    except (ScpplError, FileNotFoundError, ValueError) as err:
        if ns.debug:
            raise
        print(f"scppl: error: {_one_line(err)}", file=sys.stderr)
        return EXIT_USAGE


def _one_line(err: BaseException) -> str:
    """The error's message on one line (a worker's message may hold several)."""
    text = " ".join(line.strip() for line in str(err).splitlines() if line.strip())
    return text or type(err).__name__


if __name__ == "__main__":
    sys.exit(main())
