"""Latency of one teleop control step: prediction + drawing + stepping (target ≤ 30 ms).

Runs ``scppl teleop`` headless (SDL's dummy video driver: the same software drawing a window
does, without the display's flip) on the real simulator, driven by a scripted person who
follows the automated expert and holds takeover whenever the drawn rollout fails, as an
attentive operator would. Per control step it times

- prediction: the novice's action, its H-step closed-loop rollout judged by the takeover
  rule and, on takeover steps, the learner's record (PPL/SC-PPL: L more predicted states);
- drawing: the whole window (camera, map, path, rollout, HUD);
- stepping: ``env.step``;

and prints their medians and 90th percentiles, the total's, and the machine's load.

    python benches/teleop_latency.py                 # supervise sc-ppl, H = 5, 300 steps
    python benches/teleop_latency.py --mode drive    # no policy: the command held H steps
    python benches/teleop_latency.py --policy results/full/runs/sc-ppl-s0-70c155700a

An untrained novice fails at once and is taken over at every step, so every step predicts
all H steps (the worst case); a trained one mostly drives, and the rule then slides its
forecast by one predicted step per control step.
"""

from __future__ import annotations

import argparse
import os
import tempfile

os.environ.setdefault("SDL_VIDEODRIVER", "dummy")
os.environ.setdefault("SDL_AUDIODRIVER", "dummy")

import numpy as np  # noqa: E402

from scppl.teleop.config import TeleopConfig  # noqa: E402
from scppl.teleop.input import Command, ScriptedInput  # noqa: E402
from scppl.teleop.session import TeleopSession  # noqa: E402


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--mode", choices=("drive", "supervise"), default="supervise")
    ap.add_argument("--method", default="sc-ppl")
    ap.add_argument("--steps", type=int, default=300)
    ap.add_argument("--horizon", type=int, default=TeleopConfig.horizon)
    ap.add_argument("--terrain-seed", type=int, default=0)
    ap.add_argument("--policy", default=None, help="run directory: the novice's weights")
    ap.add_argument("--warmup", type=int, default=10, help="steps left out of the statistics")
    args = ap.parse_args()
    load_before = os.getloadavg()
    with tempfile.TemporaryDirectory() as tmp:
        holder: dict = {}

        def person(step: int) -> Command:
            s = holder["session"]
            action = np.asarray(s.expert.act(s.env.unwrapped.state()), np.float32)
            failing = bool(s.last.get("reason")) if s.last else False
            return Command(action=action, takeover=failing)

        config = TeleopConfig(
            mode=args.mode,
            method=args.method if args.mode == "supervise" else None,
            terrain_seed=args.terrain_seed,
            episodes=1000,
            steps=args.steps,
            horizon=args.horizon,
            policy=args.policy,
            realtime=False,
            datasets_path=tmp,
            dataset_id="scppl/bench-v0",
        )
        session = TeleopSession(config, ScriptedInput(person))
        holder["session"] = session
        summary = session.run()
    lat = {k: np.asarray(v[args.warmup :]) for k, v in session.latency_ms.items()}
    lat["total"] = lat["predict"] + lat["draw"] + lat["step"]
    load_after = os.getloadavg()
    print(
        f"teleop control step, {args.mode}"
        + (f" {args.method}" if args.mode == "supervise" else "")
        + (f" ({args.policy})" if args.policy else "")
        + f", H = {args.horizon}, {len(lat['total'])} steps "
        f"({summary['takeover_steps']} taken over), {os.cpu_count()} CPUs"
    )
    for name in ("predict", "draw", "step", "total"):
        v = lat[name]
        print(f"  {name:8s} median {np.median(v):6.2f} ms   p90 {np.percentile(v, 90):6.2f} ms")
    verdict = "meets" if np.median(lat["total"]) <= 30.0 else "misses"
    print(f"  target: total ≤ 30 ms per step (10 Hz with headroom): the median {verdict} it")
    print(
        "  load average (1/5/15 min) before "
        + "/".join(f"{x:.2f}" for x in load_before)
        + ", after "
        + "/".join(f"{x:.2f}" for x in load_after)
    )


if __name__ == "__main__":
    main()
