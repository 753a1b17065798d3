"""One learner gradient step on CPU: ms/step, samples/s, a per-phase breakdown, torch's profile.

    .venv/bin/python benches/train_step.py [--batch 64] [--threads 1 [2]] [--steps 30]
        [--rounds 3] [--same-samples 1536 --sizes 64 128 256 512] [--adam fused] [--profile]
        [--json out.json]

Times exactly what :func:`scppl.algorithms.base.bc_updates` does per gradient step (the BC
update; PPL/SC-PPL run the same forward/backward on a concatenated batch): sample a batch of
raw observations from a :class:`~scppl.buffers.DemoBuffer` filled with synthetic
observations of the env's shapes and dtypes (camera uint8 (3, 64, 64), lidar (675,), imu (6,),
goal (2,), action (2,)), preprocess it (``batch_tensors``), forward the default
:class:`~scppl.policy.MultimodalPolicy`, BC loss, backward, Adam step (``Learner.step``),
``loss.item()``. The batch defaults to the learners' ``TrainConfig.batch_size``.

Reported: the median over ``--steps`` whole steps after warm-up (ms/step and samples/s), per
round; the median of each phase over ``--steps × --rounds`` further steps with a clock
between phases (sample, preprocess, forward, loss + backward, optimiser = zero_grad + Adam
step); the FLOPs of one forward +
backward (``torch.utils.flop_counter``) and the GFLOP/s they make; with ``--same-samples N``
the samples/s of batches ``--sizes`` each processing N samples (fewer, larger steps: a
candidate of issue #31, measured only); with ``--profile`` the top-10 ops by self CPU time of
``torch.profiler`` over ``--steps`` steps and the convolutions by input shape (per layer).
``--adam foreach|fused`` swaps torch's multi-tensor or fused Adam in for the library's
per-tensor one. Measures only: nothing here changes the library.
"""

from __future__ import annotations

import argparse
import datetime
import json
import statistics
import time

import numpy as np
import torch
from torch.utils.flop_counter import FlopCounterMode

from scppl.algorithms.base import Learner, batch_tensors, bc_loss
from scppl.buffers import DemoBuffer
from scppl.machine import cpu_model
from scppl.policy import MultimodalPolicy, PolicyConfig
from scppl.preprocess import OBS_DTYPES, OBS_KEYS, OBS_SHAPES
from scppl.train_config import TrainConfig

PHASES = ("sample", "preprocess", "forward", "loss+backward", "optimiser")
CPU = torch.device("cpu")


def filled_buffer(rows: int, seed: int = 0) -> DemoBuffer:
    """A D_h of ``rows`` synthetic labelled states with the env's shapes and dtypes."""
    r = np.random.default_rng(seed)
    obs: dict[str, np.ndarray] = {}
    for k in OBS_KEYS:
        shape = (rows, *OBS_SHAPES[k])
        if OBS_DTYPES[k] == np.uint8:
            obs[k] = r.integers(0, 256, shape, dtype=np.uint8)
        elif k == "goal":  # (distance m, heading rad)
            obs[k] = np.stack([r.uniform(0, 30, rows), r.uniform(-np.pi, np.pi, rows)], 1)
        else:
            obs[k] = r.random(shape, dtype=np.float32)
        obs[k] = obs[k].astype(OBS_DTYPES[k])
    actions = np.stack([r.uniform(0, 1, rows), r.uniform(-1, 1, rows)], 1).astype(np.float32)
    buf = DemoBuffer(1)
    buf.add_demos(obs, actions)
    return buf


def make_learner(adam: str = "library", seed: int = 0) -> Learner:
    """The default single policy with its Adam optimiser, as every single-policy learner has;
    ``adam`` = ``foreach`` or ``fused`` swaps in torch's multi-tensor or fused Adam (bench
    only, to size that part of the optimiser phase)."""
    torch.manual_seed(seed)
    learner = Learner(MultimodalPolicy(PolicyConfig()), lr=TrainConfig().lr, device=CPU)
    if adam != "library":
        kw = {"foreach": True} if adam == "foreach" else {"fused": True}
        learner.optimizer = torch.optim.Adam(learner.module.parameters(), lr=TrainConfig().lr, **kw)
    return learner


def step(learner: Learner, buf: DemoBuffer, batch: int, rng: np.random.Generator) -> float:
    """One gradient step, the body of ``bc_updates``'s loop."""
    obs, (a,) = batch_tensors(buf.sample(batch, rng), learner.device, "action")
    loss = bc_loss(learner.module(obs), a)
    learner.step(loss)
    return loss.item()


def phased_step(
    learner: Learner, buf: DemoBuffer, batch: int, rng: np.random.Generator
) -> dict[str, float]:
    """The same step with a clock between phases (CPU ops are synchronous); seconds each."""
    t = [time.perf_counter()]
    raw = buf.sample(batch, rng)
    t.append(time.perf_counter())
    obs, (a,) = batch_tensors(raw, learner.device, "action")
    t.append(time.perf_counter())
    mu = learner.module(obs)
    t.append(time.perf_counter())
    loss = bc_loss(mu, a)
    learner.optimizer.zero_grad(set_to_none=True)
    loss.backward()
    t.append(time.perf_counter())
    learner.optimizer.step()
    loss.item()
    t.append(time.perf_counter())
    return {p: t[i + 1] - t[i] for i, p in enumerate(PHASES)}


def median_step_s(fn, steps: int, warmup: int) -> float:  # noqa: ANN001 - a closure
    """Median wall time of ``fn()`` in seconds."""
    for _ in range(warmup):
        fn()
    times = []
    for _ in range(steps):
        t0 = time.perf_counter()
        fn()
        times.append(time.perf_counter() - t0)
    return statistics.median(times)


def step_gflop(learner: Learner, buf: DemoBuffer, batch: int) -> float:
    """GFLOP of one forward + backward (convolutions and matmuls, as torch counts them)."""
    obs, (a,) = batch_tensors(buf.sample(batch, np.random.default_rng(1)), CPU, "action")
    with FlopCounterMode(display=False) as fc:
        loss = bc_loss(learner.module(obs), a)
        loss.backward()
    learner.optimizer.zero_grad(set_to_none=True)
    return fc.get_total_flops() / 1e9


def profile_top(learner: Learner, buf: DemoBuffer, batch: int, steps: int) -> dict[str, list]:
    """Top-10 ops by self CPU time over ``steps`` steps (per step), and the convolutions
    (forward and backward) by input shape, i.e. per layer."""
    rng = np.random.default_rng(2)
    for _ in range(3):
        step(learner, buf, batch, rng)
    activities = [torch.profiler.ProfilerActivity.CPU]
    with torch.profiler.profile(activities=activities, record_shapes=True) as prof:
        for _ in range(steps):
            step(learner, buf, batch, rng)
    events = sorted(prof.key_averages(), key=lambda e: e.self_cpu_time_total, reverse=True)
    total = sum(e.self_cpu_time_total for e in events)

    def entry(e: torch.autograd.profiler_util.FunctionEventAvg) -> dict:
        return {
            "op": e.key,
            "self_ms_per_step": e.self_cpu_time_total / 1e3 / steps,
            "share": e.self_cpu_time_total / total,
            "calls_per_step": e.count / steps,
        }

    convs = [
        {**entry(e), "input_shapes": str(e.input_shapes[:2])}
        for e in prof.key_averages(group_by_input_shape=True)
        if e.key in ("aten::mkldnn_convolution", "aten::convolution_backward")
    ]
    convs.sort(key=lambda c: c["self_ms_per_step"], reverse=True)
    return {"top10": [entry(e) for e in events[:10]], "convolutions": convs}


def bench(args: argparse.Namespace, threads: int, buf: DemoBuffer) -> dict:
    """All figures at ``threads`` intra-op threads."""
    torch.set_num_threads(threads)
    learner = make_learner(args.adam)
    learner.module.train()
    rng = np.random.default_rng(0)
    b = args.batch
    rounds = []
    for _ in range(args.rounds):
        s = median_step_s(lambda: step(learner, buf, b, rng), args.steps, args.warmup)
        rounds.append(1e3 * s)
    phases: dict[str, list[float]] = {p: [] for p in PHASES}
    for _ in range(args.warmup):
        phased_step(learner, buf, b, rng)
    for _ in range(args.steps * args.rounds):
        for p, dt in phased_step(learner, buf, b, rng).items():
            phases[p].append(1e3 * dt)
    row: dict = {
        "threads": threads,
        "batch": b,
        "step_ms_rounds": rounds,
        "step_ms": statistics.median(rounds),
        "phase_ms": {p: statistics.median(v) for p, v in phases.items()},
        "gflop_per_step": step_gflop(learner, buf, b),
    }
    row["samples_per_s"] = b / row["step_ms"] * 1e3
    row["gflop_per_s"] = row["gflop_per_step"] / row["step_ms"] * 1e3
    if args.same_samples:
        sizes = {}
        for size in args.sizes:
            n = max(1, args.same_samples // size)
            step(learner, buf, size, rng)  # warm the kernels of this shape
            walls = []
            for _ in range(args.rounds):
                t0 = time.perf_counter()
                for _ in range(n):
                    step(learner, buf, size, rng)
                walls.append(time.perf_counter() - t0)
            sizes[size] = [n * size / w for w in walls]
        row["same_samples"] = {"samples": args.same_samples, "samples_per_s": sizes}
    if args.profile:
        row["profile"] = profile_top(learner, buf, b, args.steps)
    return row


def fmt_range(values: list[float], digits: int = 1) -> str:
    """``lo–hi`` (or one value)."""
    lo, hi = min(values), max(values)
    return (
        f"{lo:.{digits}f}"
        if f"{lo:.{digits}f}" == f"{hi:.{digits}f}"
        else (f"{lo:.{digits}f}–{hi:.{digits}f}")
    )


def main() -> None:
    """Print Markdown tables (and optionally write JSON)."""
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("--batch", type=int, default=TrainConfig().batch_size)
    parser.add_argument("--threads", type=int, nargs="+", default=[1])
    parser.add_argument("--steps", type=int, default=30, help="timed steps per round")
    parser.add_argument("--warmup", type=int, default=5)
    parser.add_argument("--rounds", type=int, default=3)
    parser.add_argument("--buffer", type=int, default=4096, help="rows of synthetic D_h")
    parser.add_argument(
        "--same-samples", type=int, default=0, metavar="N", help="samples/s of --sizes on N"
    )
    parser.add_argument("--sizes", type=int, nargs="+", default=[64, 128, 256, 512])
    parser.add_argument(
        "--adam", choices=("library", "foreach", "fused"), default="library", help="optimiser"
    )
    parser.add_argument("--profile", action="store_true", help="torch.profiler top-10 ops")
    parser.add_argument("--json", default=None, help="also write the rows to this file")
    args = parser.parse_args()

    now = datetime.datetime.now(datetime.UTC).strftime("%Y-%m-%d %H:%M UTC")
    print(f"{cpu_model()}, torch {torch.__version__} ({torch.backends.cpu.get_cpu_capability()})")
    print(
        f"{now}; batch {args.batch}, {args.rounds} rounds × {args.steps} steps, Adam: {args.adam}\n"
    )
    buf = filled_buffer(args.buffer)
    rows = [bench(args, t, buf) for t in args.threads]

    print("| threads | batch | ms/step (rounds) | samples/s | GFLOP/step | GFLOP/s |")
    print("|---:|---:|---:|---:|---:|---:|")
    for r in rows:
        print(
            f"| {r['threads']} | {r['batch']} | {r['step_ms']:.1f} "
            f"({fmt_range(r['step_ms_rounds'])}) | {r['samples_per_s']:.0f} "
            f"| {r['gflop_per_step']:.2f} | {r['gflop_per_s']:.1f} |"
        )
    print("\n| threads | " + " | ".join(f"{p} ms" for p in PHASES) + " | sum ms |")
    print("|---:|" + "---:|" * (len(PHASES) + 1))
    for r in rows:
        ph = r["phase_ms"]
        cells = [f"{ph[p]:.2f} ({ph[p] / sum(ph.values()):.0%})" for p in PHASES]
        print(f"| {r['threads']} | " + " | ".join(cells) + f" | {sum(ph.values()):.1f} |")
    if args.same_samples:
        print(f"\nsamples/s at {args.same_samples} samples per round (range over rounds):\n")
        print("| threads | " + " | ".join(f"batch {s}" for s in args.sizes) + " |")
        print("|---:|" + "---:|" * len(args.sizes))
        for r in rows:
            sps = r["same_samples"]["samples_per_s"]
            print(
                f"| {r['threads']} | " + " | ".join(fmt_range(sps[s], 0) for s in args.sizes) + " |"
            )
    if args.profile:
        for r in rows:
            print(f"\ntop ops by self CPU time, {r['threads']} thread(s), batch {r['batch']}:\n")
            print("| op | self ms/step | share | calls/step |")
            print("|---|---:|---:|---:|")
            for e in r["profile"]["top10"]:
                print(
                    f"| `{e['op']}` | {e['self_ms_per_step']:.2f} | {e['share']:.1%} "
                    f"| {e['calls_per_step']:g} |"
                )
            print("\nconvolutions by input shapes (first two inputs):\n")
            print("| op | input shapes | self ms/step | share |")
            print("|---|---|---:|---:|")
            for e in r["profile"]["convolutions"]:
                print(
                    f"| `{e['op']}` | {e['input_shapes']} | {e['self_ms_per_step']:.2f} "
                    f"| {e['share']:.1%} |"
                )
    if args.json:
        with open(args.json, "w") as fh:
            json.dump({"cpu": cpu_model(), "time": now, "rows": rows}, fh, indent=1)


if __name__ == "__main__":
    main()
