"""Where a teleop session's commands come from: keyboard, gamepad, or a script.

Every source turns the pygame events of one frame into a :class:`Command`: the velocity the
person asks for, whether they hold takeover, and one-shot requests (pause, reset, quit).
The session pumps pygame's event queue once per control step and hands the events to
:meth:`InputSource.read`, so a test can inject events (``pygame.event.post``) or use a
:class:`ScriptedInput` and never needs a display.

Keyboard (:class:`KeyboardInput`): W/S forward/backward, A/D turn left/right (A makes yaw
increase: ω > 0 is counter-clockwise seen from above, the ENU convention), hold SPACE to
take over, E pauses, R resets the episode, Esc or Q quits. Held keys are tracked from
KEYDOWN/KEYUP events rather than ``pygame.key.get_pressed()``, which injected events do not
update.

Gamepad (:class:`JoystickInput`): left stick vertical → v, right stick horizontal (or the
left one's) → ω, a deadman/takeover button held to take over, start → pause, back → reset.
"""

from __future__ import annotations

from abc import ABC, abstractmethod
from collections.abc import Callable, Sequence
from dataclasses import dataclass, field, replace
from typing import Any

import numpy as np

from scppl.errors import ConfigError
from scppl.types import ACTION_HIGH

INPUT_KINDS = ("keyboard", "joystick")
"""Input devices a person can choose on the command line (``--input``)."""


class NoJoystickError(ConfigError):
    """``--input joystick`` but pygame finds no gamepad."""


@dataclass(frozen=True)
class Command:
    """What the person asks for on one control step.

    Attributes:
        action: ``(v m/s, ω rad/s)`` float32 (2,), within the env's action bounds.
        takeover: the person holds takeover (SPACE or the deadman button).
        pause: toggle pause (one-shot).
        reset: end the episode now and start the next one (one-shot).
        quit: close the session (one-shot; also the window's close button).
    """

    action: np.ndarray = field(default_factory=lambda: np.zeros(2, np.float32))
    takeover: bool = False
    pause: bool = False
    reset: bool = False
    quit: bool = False


class InputSource(ABC):
    """A source of :class:`Command`s, one per control step."""

    @abstractmethod
    def read(self, events: Sequence[Any], step: int) -> Command:
        """The command for control step ``step`` given this frame's pygame events."""

    def close(self) -> None:  # noqa: B027 - optional hook
        """Release the device (no-op by default)."""


def _quit_requested(events: Sequence[Any]) -> bool:
    import pygame

    return any(e.type == pygame.QUIT for e in events)


class KeyboardInput(InputSource):
    """W/S/A/D velocity, SPACE takeover, E pause, R reset, Esc/Q quit.

    Args:
        linear_speed: v while W (or −v while S) is held, m/s.
        angular_speed: ω while A (or −ω while D) is held, rad/s.
    """

    def __init__(self, linear_speed: float = 1.0, angular_speed: float = 1.0) -> None:
        import pygame

        for name, value in (("linear_speed", linear_speed), ("angular_speed", angular_speed)):
            if not 0.0 < value <= float(ACTION_HIGH[0]):
                raise ConfigError(f"{name} must be in (0, {ACTION_HIGH[0]}], got {value}")
        self.linear_speed, self.angular_speed = float(linear_speed), float(angular_speed)
        self.held: set[int] = set()
        """Key codes currently held down (from KEYDOWN/KEYUP)."""
        self._pg = pygame

    def read(self, events: Sequence[Any], step: int) -> Command:
        """Update the held keys from ``events`` and map them to a command."""
        pg = self._pg
        pause = reset = quit_ = False
        for e in events:
            if e.type == pg.KEYDOWN:
                self.held.add(e.key)
                pause |= e.key == pg.K_e
                reset |= e.key == pg.K_r
                quit_ |= e.key in (pg.K_ESCAPE, pg.K_q)
            elif e.type == pg.KEYUP:
                self.held.discard(e.key)
        h = self.held
        v = self.linear_speed * ((pg.K_w in h) - (pg.K_s in h))
        w = self.angular_speed * ((pg.K_a in h) - (pg.K_d in h))
        return Command(
            action=np.array([v, w], np.float32),
            takeover=pg.K_SPACE in h,
            pause=pause,
            reset=reset,
            quit=quit_ or _quit_requested(events),
        )


@dataclass(frozen=True)
class JoystickLayout:
    """Axis and button numbers of a gamepad (defaults: an Xbox-style pad under SDL).

    Attributes:
        linear_axis: stick axis for v (pushed forward reads negative, as on most pads).
        angular_axis: stick axis for ω (pushed left reads negative).
        takeover_button: the deadman/takeover button, held to take over.
        pause_button, reset_button: one-shot buttons.
        deadzone: stick values below this magnitude read as 0.
    """

    linear_axis: int = 1
    angular_axis: int = 3
    takeover_button: int = 5
    pause_button: int = 7
    reset_button: int = 6
    deadzone: float = 0.1


class JoystickInput(InputSource):
    """A gamepad through pygame's joystick API (the first one found by default).

    Raises:
        NoJoystickError: no gamepad is connected (the message names ``--input keyboard``).
    """

    def __init__(
        self,
        index: int = 0,
        layout: JoystickLayout | None = None,
        max_linear: float = 2.0,
        max_angular: float = 2.0,
    ) -> None:
        import pygame

        pygame.joystick.init()
        count = pygame.joystick.get_count()
        if count == 0:
            raise NoJoystickError(
                "no joystick found: connect a gamepad, or drive with the keyboard "
                "(--input keyboard: W/S/A/D to drive, hold SPACE to take over)"
            )
        if not 0 <= index < count:
            raise ConfigError(f"joystick index must be in [0, {count - 1}], got {index}")
        self.stick = pygame.joystick.Joystick(index)
        self.layout = layout or JoystickLayout()
        self.max_linear, self.max_angular = float(max_linear), float(max_angular)
        self._pg = pygame

    def _axis(self, i: int) -> float:
        if i >= self.stick.get_numaxes():
            return 0.0
        x = float(self.stick.get_axis(i))
        return 0.0 if abs(x) < self.layout.deadzone else x

    def read(self, events: Sequence[Any], step: int) -> Command:
        """Sticks → (v, ω); the held takeover button; pause/reset on button presses."""
        lay, pg = self.layout, self._pg
        pressed = {e.button for e in events if e.type == pg.JOYBUTTONDOWN}
        held = lay.takeover_button < self.stick.get_numbuttons() and bool(
            self.stick.get_button(lay.takeover_button)
        )
        v = -self._axis(lay.linear_axis) * self.max_linear
        w = -self._axis(lay.angular_axis) * self.max_angular
        return Command(
            action=np.clip(np.array([v, w], np.float32), -ACTION_HIGH, ACTION_HIGH),
            takeover=held,
            pause=lay.pause_button in pressed,
            reset=lay.reset_button in pressed,
            quit=_quit_requested(events),
        )

    def close(self) -> None:
        """Release the gamepad."""
        self.stick.quit()


Script = Callable[[int], Command]
"""``step → Command``: what a scripted driver does at each control step."""


class ScriptedInput(InputSource):
    """Commands from a script: a list (one per step; the last one repeats) or a callable.

    For tests and for driving a session with the automated expert (:meth:`from_expert`).
    Pygame events are ignored except the window's close button.
    """

    def __init__(self, script: Sequence[Command] | Script) -> None:
        if not callable(script) and len(script) == 0:
            raise ConfigError("a scripted input needs at least one command")
        self.script = script

    def read(self, events: Sequence[Any], step: int) -> Command:
        """The scripted command for ``step``."""
        if callable(self.script):
            cmd = self.script(step)
        else:
            cmd = self.script[min(step, len(self.script) - 1)]
        return replace(cmd, quit=True) if _quit_requested(events) else cmd

    @classmethod
    def from_expert(
        cls, session_expert: Callable[[], Any], takeover: Callable[[int], bool] | None = None
    ) -> ScriptedInput:
        """Drive with the automated expert: ``session_expert()`` returns ``(expert, env)``
        of the running episode; ``takeover(step)`` says when to hold takeover (never by
        default)."""

        def script(step: int) -> Command:
            expert, env = session_expert()
            action = np.asarray(expert.act(env.unwrapped.state()), np.float32)
            return Command(action=action, takeover=bool(takeover and takeover(step)))

        return cls(script)


def make_input(kind: str, **kw: Any) -> InputSource:
    """The person's input device by name: ``keyboard`` or ``joystick``."""
    if kind == "keyboard":
        return KeyboardInput(**kw)
    if kind == "joystick":
        return JoystickInput(**kw)
    raise ConfigError(f"input must be one of {INPUT_KINDS}, got {kind!r}")
