"""Teleoperation: a person drives or supervises a learner in a pygame window.

``scppl teleop --drive`` or ``--supervise --method {hg-dagger, ppl, sc-ppl}``
(docs/teleop.md). Parts, one concept per module:

- :mod:`~scppl.teleop.input`: where commands come from (keyboard, gamepad, script);
- :mod:`~scppl.teleop.window`: the window (camera, elevation map, rollout, HUD);
- :mod:`~scppl.teleop.session`: the 10 Hz loop, the learner, the takeovers;
- :mod:`~scppl.teleop.dataset`: every run as a Minari dataset.

This package sits at the top, beside the CLI: it uses the env, the expert, the learners and
the checkpoints, and nothing below imports it. pygame and Minari (``pip install
'scppl[teleop]'``) are imported only here and by :mod:`scppl.datasets`, so ``import scppl``
never needs them.
"""

import os

os.environ.setdefault("PYGAME_HIDE_SUPPORT_PROMPT", "1")  # no banner in the CLI's output
