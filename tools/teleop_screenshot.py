"""A picture of the teleop window for the docs (``docs/img/teleop.png``), drawn headless.

A scripted person drives like the automated expert (``--mode drive``, the default) or
supervises (``--mode supervise``: holds takeover while the predicted rollout fails), with a
trained policy as the novice (default: the committed study's SC-PPL, seed 0) whose rollout
is drawn, on a training terrain. The window is saved at the first failing prediction after
``--after`` steps (a red rollout), or after ``--steps``.

    python tools/teleop_screenshot.py --out docs/img/teleop.png
"""

from __future__ import annotations

import argparse
import os
import tempfile
from pathlib import Path

os.environ.setdefault("SDL_VIDEODRIVER", "dummy")
os.environ.setdefault("SDL_AUDIODRIVER", "dummy")

import numpy as np  # noqa: E402

from scppl.teleop.config import TeleopConfig  # noqa: E402
from scppl.teleop.input import Command, ScriptedInput  # noqa: E402
from scppl.teleop.session import TeleopSession  # noqa: E402

REPO = Path(__file__).resolve().parents[1]


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--policy", default=str(REPO / "results/full/runs/sc-ppl-s0-70c155700a"))
    ap.add_argument("--steps", type=int, default=150)
    ap.add_argument("--terrain-seed", type=int, default=3)
    ap.add_argument("--route-seed", type=int, default=1)
    ap.add_argument("--mode", choices=("drive", "supervise"), default="drive")
    ap.add_argument("--after", type=int, default=20)
    ap.add_argument("--out", type=Path, default=REPO / "docs/img/teleop.png")
    args = ap.parse_args()
    holder: dict = {}

    def person(step: int) -> Command:
        s = holder["session"]
        action = np.asarray(s.expert.act(s.env.unwrapped.state()), np.float32)
        return Command(action=action, takeover=bool(s.last.get("reason")) if s.last else False)

    with tempfile.TemporaryDirectory() as tmp:
        config = TeleopConfig(
            mode=args.mode,
            method="sc-ppl" if args.mode == "supervise" else None,
            policy=args.policy,
            terrain_seed=args.terrain_seed,
            route_seed=args.route_seed,
            steps=args.steps,
            realtime=False,
            show_expert=True,
            datasets_path=tmp,
            dataset_id="scppl/screenshot-v0",
        )
        session = TeleopSession(config, ScriptedInput(person))
        holder["session"] = session
        # Stop at the first failing prediction after a few steps (a red rollout and the
        # TAKEOVER banner), or after --steps.
        while session.t < args.steps - 1 and session.control_step():
            if session.t >= args.after and session.last.get("reason"):
                break
        args.out.parent.mkdir(parents=True, exist_ok=True)
        assert session.view is not None
        session.view.save(str(args.out))
        session.run()
    print(f"wrote {args.out}")


if __name__ == "__main__":
    main()
