"""Policy size and CPU latency: parameter count, batch-1 / batch-256 inference, one train step.

    .venv/bin/python benches/policy_latency.py [--threads 1 2] [--json out.json]

Times ``PolicyActor.act`` end to end (raw observation dict → preprocessing → network →
env-scale action) under ``torch.inference_mode``, median over repeats after warm-up, and one
Adam step of the BC loss on a batch of 128. ``--layout-ab`` also times the reference-pairs PPL
update's batch of 192 (64 demos + 64 positive + 64 negative states) with the camera CNN in
NCHW and in NHWC (channels-last, the default for training), in alternating rounds so both
see the same load.
"""

from __future__ import annotations

import argparse
import json
import statistics
import time
from collections.abc import Callable

import numpy as np
import torch

from scppl.algorithms.base import bc_loss
from scppl.policy import (
    EnsemblePolicy,
    MultimodalEncoder,
    MultimodalPolicy,
    PolicyActor,
    PolicyConfig,
    parameter_count,
)
from scppl.preprocess import to_tensors


def random_obs(batch: int | None, seed: int = 0) -> dict[str, np.ndarray]:
    """Raw observations with the env's shapes and dtypes."""
    r = np.random.default_rng(seed)
    lead = () if batch is None else (batch,)
    return {
        "camera": r.integers(0, 256, (*lead, 3, 64, 64), dtype=np.uint8),
        "lidar": r.random((*lead, 675), dtype=np.float32),
        "imu": r.standard_normal((*lead, 6)).astype(np.float32),
        "goal": r.random((*lead, 2)).astype(np.float32),
        "proprio": (r.random((*lead, 4)) * 4 - 2).astype(np.float32),
    }


def median_ms(fn: Callable[[], object], repeats: int, warmup: int = 5) -> float:
    """Median wall time of ``fn`` in milliseconds."""
    for _ in range(warmup):
        fn()
    times = []
    for _ in range(repeats):
        t0 = time.perf_counter()
        fn()
        times.append(time.perf_counter() - t0)
    return 1e3 * statistics.median(times)


def bench(name: str, module: torch.nn.Module, threads: int) -> dict[str, object]:
    """Latencies of one architecture at ``threads`` intra-op threads."""
    torch.set_num_threads(threads)
    actor = PolicyActor(module)
    one, many, train_batch = random_obs(None), random_obs(256), random_obs(128)
    opt = torch.optim.Adam(module.parameters(), lr=1e-4)
    target = torch.zeros(128, 2)

    def train_step() -> None:
        loss = bc_loss(module(to_tensors(train_batch)), target)
        opt.zero_grad()
        loss.backward()
        opt.step()

    row = {
        "policy": name,
        "threads": threads,
        "parameters": parameter_count(module),
        "batch1_ms": median_ms(lambda: actor.act(one), 300),
        "batch256_ms": median_ms(lambda: actor.act(many), 20),
    }
    module.train()
    row["train_step_b128_ms"] = median_ms(train_step, 10, warmup=2)
    return row


def layout_ab(threads: int, rounds: int) -> dict[str, float]:
    """Median train-step ms at batch 192 with the camera CNN in NCHW vs NHWC, interleaved."""
    torch.set_num_threads(threads)
    module = MultimodalPolicy(PolicyConfig()).train()
    opt = torch.optim.Adam(module.parameters(), lr=1e-4)
    batch, target = random_obs(192), torch.zeros(192, 2)

    def train_step() -> None:
        loss = bc_loss(module(to_tensors(batch)), target)
        opt.zero_grad()
        loss.backward()
        opt.step()

    times: dict[bool, list[float]] = {False: [], True: []}
    try:
        for _ in range(rounds):
            for nhwc in (False, True):
                MultimodalEncoder.nhwc_training = nhwc
                times[nhwc].append(median_ms(train_step, 3, warmup=1))
    finally:
        MultimodalEncoder.nhwc_training = True
    return {
        "threads": threads,
        "nchw_ms": statistics.median(times[False]),
        "nhwc_ms": statistics.median(times[True]),
    }


def main() -> None:
    """Print a Markdown table (and optionally write JSON)."""
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("--threads", type=int, nargs="+", default=[1, 2])
    parser.add_argument("--json", default=None, help="also write the rows to this file")
    parser.add_argument(
        "--layout-ab", type=int, default=0, metavar="ROUNDS", help="NCHW vs NHWC train step"
    )
    args = parser.parse_args()
    if args.layout_ab:
        for t in args.threads:
            r = layout_ab(t, args.layout_ab)
            print(
                f"train step, batch 192, {t} thread(s): NCHW {r['nchw_ms']:.1f} ms, "
                f"NHWC {r['nhwc_ms']:.1f} ms ({r['nhwc_ms'] / r['nchw_ms'] - 1:+.0%})"
            )
        return
    torch.manual_seed(0)
    archs = {
        "single (BC, PPL, SC-PPL)": lambda: MultimodalPolicy(PolicyConfig()),
        "MoE K=3": lambda: MultimodalPolicy(PolicyConfig(num_heads=3)),
        "ensemble K=3": lambda: EnsemblePolicy(PolicyConfig(), 3),
    }
    rows = [bench(n, make(), t) for t in args.threads for n, make in archs.items()]
    cols = ["policy", "threads", "parameters", "batch1_ms", "batch256_ms", "train_step_b128_ms"]
    print("| " + " | ".join(cols) + " |")
    print("|" + "---|" * len(cols))
    for r in rows:
        cells = [f"{r[c]:.3f}" if isinstance(r[c], float) else str(r[c]) for c in cols]
        print("| " + " | ".join(cells) + " |")
    if args.json:
        with open(args.json, "w") as fh:
            json.dump(rows, fh, indent=1)


if __name__ == "__main__":
    main()
