"""The teleop window: camera, top-down elevation map, predicted rollout and HUD (pygame).

Layout (768 × 512 px by default)::

    +-------------+---------------------------+
    |  camera     |  elevation map, north up, |
    |  (256²)     |  centred on the robot:    |
    +-------------+  goalpoints, expert path, |
    |  HUD        |  robot, predicted rollout |
    +-------------+---------------------------+

The map shows ``map_span_m`` metres across; the robot is a white triangle pointing along its
yaw; goalpoints are magenta rings of the reach radius (the current one filled); the
expert's reference path is yellow; the novice's predicted rollout is a polyline with a dot at
every predicted position, :data:`FAIL_COLOUR` when the takeover rule predicts failure and
:data:`OK_COLOUR` when it does not; the expert's own predicted rollout, when shown, is
:data:`EXPERT_COLOUR`. The rollout is drawn last, on top of everything, so the pixel at a
predicted position is its colour (the tests read them back).

With SDL's dummy video driver (``SDL_VIDEODRIVER=dummy``) the same code draws into an
off-screen surface: no display is needed.
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from dataclasses import dataclass, field
from typing import Any

import numpy as np

OK_COLOUR = (40, 200, 60)
"""Predicted rollout the takeover rule accepts."""
FAIL_COLOUR = (230, 40, 40)
"""Predicted rollout the takeover rule rejects."""
EXPERT_COLOUR = (60, 120, 255)
"""The expert's predicted rollout."""
PATH_COLOUR = (250, 215, 0)
GOAL_COLOUR = (230, 0, 230)
ROBOT_COLOUR = (255, 255, 255)
BACKGROUND = (24, 24, 28)
TEXT_COLOUR = (230, 230, 230)
CAMERA_PX = 256
MAP_PX = 512
DOT_RADIUS = 4


@dataclass
class Frame:
    """Everything one picture shows (world coordinates in metres, ENU).

    Attributes:
        camera: the observation's camera, uint8 (3, H, W).
        position: robot position (3,); yaw: heading (rad).
        goalpoints: (N, 2); waypoint_index: the goalpoint being driven to; reach_radius (m).
        expert_path: (M, 3) the expert's reference path.
        rollout: (H + 1, 3) predicted positions, the current one first (may be empty).
        rollout_fails: the takeover rule rejects that rollout.
        expert_rollout: (K, 3) the expert's predicted positions, or empty.
        hud: lines of text for the HUD panel, top to bottom.
        takeover: the person's action is executed (the HUD's banner turns red).
        banner: the banner's text (default: ``TAKEOVER`` or ``novice drives``).
    """

    camera: np.ndarray
    position: np.ndarray
    yaw: float
    goalpoints: np.ndarray
    waypoint_index: int
    reach_radius: float
    expert_path: np.ndarray
    rollout: np.ndarray = field(default_factory=lambda: np.zeros((0, 3)))
    rollout_fails: bool = False
    expert_rollout: np.ndarray = field(default_factory=lambda: np.zeros((0, 3)))
    hud: Sequence[str] = ()
    takeover: bool = False
    banner: str = ""


def elevation_image(heightfield: np.ndarray, cell_size: float) -> np.ndarray:
    """An RGB uint8 (rows, cols, 3) picture of the terrain: height colours with hill shading.

    Colours run from deep green (low) through tan to white (high); shading from the
    north-west makes slopes readable.
    """
    h = np.asarray(heightfield, np.float64)
    lo, hi = float(h.min()), float(h.max())
    t = (h - lo) / max(hi - lo, 1e-9)
    stops = np.array([0.0, 0.35, 0.7, 1.0])
    colours = np.array([[30, 90, 40], [110, 150, 70], [170, 140, 100], [240, 240, 240]], float)
    rgb = np.stack([np.interp(t, stops, colours[:, i]) for i in range(3)], axis=-1)
    gy, gx = np.gradient(h, cell_size)
    shade = np.clip(1.0 + 0.5 * (gx - gy), 0.55, 1.3)  # light from −x, +y (north-west)
    return np.clip(rgb * shade[..., None], 0, 255).astype(np.uint8)


class TeleopView:
    """Draws :class:`Frame`s into a pygame window (or the dummy driver's surface).

    Args:
        heightfield, cell_size: the terrain (``heights[row, col]``, row ↔ y, col ↔ x,
            origin at the grid centre).
        map_span_m: metres across the map panel.
        title: the window's caption.
    """

    def __init__(
        self,
        heightfield: np.ndarray,
        cell_size: float,
        *,
        map_span_m: float = 16.0,
        title: str = "scppl teleop",
    ) -> None:
        import pygame

        if not 2.0 <= map_span_m <= 2000.0:
            from scppl.errors import ConfigError

            raise ConfigError(f"map_span_m must be in [2, 2000], got {map_span_m}")
        self.pg = pygame
        pygame.display.init()
        pygame.font.init()
        self.size = (CAMERA_PX + MAP_PX, MAP_PX)
        self.screen = pygame.display.set_mode(self.size)
        pygame.display.set_caption(title)
        self.font = pygame.font.Font(None, 20)
        self.big_font = pygame.font.Font(None, 30)
        self.map_span_m = float(map_span_m)
        self.ppm = MAP_PX / self.map_span_m
        """Map pixels per metre."""
        self.centre = np.zeros(2)
        """World (x, y) at the map panel's centre in the last drawn frame."""
        self.set_terrain(heightfield, cell_size)

    def set_terrain(self, heightfield: np.ndarray, cell_size: float) -> None:
        """Precompute the terrain picture (one pixel per cell, north up)."""
        img = elevation_image(heightfield, cell_size)[::-1]  # row 0 (lowest y) at the bottom
        self.rows, self.cols = img.shape[:2]
        self.cell_size = float(cell_size)
        self.terrain = self.pg.surfarray.make_surface(np.ascontiguousarray(img.transpose(1, 0, 2)))

    # -- coordinates -------------------------------------------------------------------
    def world_to_screen(self, xy: np.ndarray) -> np.ndarray:
        """Screen pixels (N, 2) of world points (N, 2+) in the last drawn frame's map."""
        p = np.atleast_2d(np.asarray(xy, np.float64))[:, :2]
        sx = CAMERA_PX + MAP_PX / 2 + (p[:, 0] - self.centre[0]) * self.ppm
        sy = MAP_PX / 2 - (p[:, 1] - self.centre[1]) * self.ppm
        return np.stack([sx, sy], axis=1)

    def _pixel_of_cell_edge(self, col: float, row_from_top: float) -> tuple[float, float]:
        """Screen position of the image-pixel corner (col, row_from_top)."""
        x = (col - (self.cols - 1) / 2 - 0.5) * self.cell_size
        y = ((self.rows - 1 - row_from_top) - (self.rows - 1) / 2 + 0.5) * self.cell_size
        s = self.world_to_screen(np.array([[x, y]]))[0]
        return float(s[0]), float(s[1])

    # -- drawing -----------------------------------------------------------------------
    def draw(self, frame: Frame) -> Any:
        """Draw ``frame``; returns the window's surface (also shown on a real display)."""
        pg, screen = self.pg, self.screen
        screen.fill(BACKGROUND)
        self.centre = np.asarray(frame.position, np.float64)[:2].copy()
        self._draw_map()
        screen.set_clip(pg.Rect(CAMERA_PX, 0, MAP_PX, MAP_PX))
        self._draw_goals(frame)
        self._polyline(self._near(frame.expert_path), PATH_COLOUR, 2)
        self._draw_robot(frame.position, frame.yaw)
        if len(frame.expert_rollout):
            self._polyline(frame.expert_rollout, EXPERT_COLOUR, 2, dots=True)
        if len(frame.rollout):
            colour = FAIL_COLOUR if frame.rollout_fails else OK_COLOUR
            self._polyline(frame.rollout, colour, 3, dots=True)
        screen.set_clip(None)
        self._draw_camera(frame.camera)
        self._draw_hud(frame)
        pg.display.flip()
        return screen

    def _draw_map(self) -> None:
        half = self.map_span_m / 2
        # Image-pixel window covering the view (clipped to the terrain).
        cx = self.centre[0] / self.cell_size + (self.cols - 1) / 2 + 0.5
        cy = (self.rows - 1) - (self.centre[1] / self.cell_size + (self.rows - 1) / 2) + 0.5
        span = half / self.cell_size
        c0, c1 = (
            max(int(math.floor(cx - span)) - 1, 0),
            min(int(math.ceil(cx + span)) + 1, self.cols),
        )
        r0, r1 = (
            max(int(math.floor(cy - span)) - 1, 0),
            min(int(math.ceil(cy + span)) + 1, self.rows),
        )
        if c1 <= c0 or r1 <= r0:
            return
        part = self.terrain.subsurface(self.pg.Rect(c0, r0, c1 - c0, r1 - r0))
        x0, y0 = self._pixel_of_cell_edge(c0, r0)
        x1, y1 = self._pixel_of_cell_edge(c1, r1)
        w, h = max(int(round(x1 - x0)), 1), max(int(round(y1 - y0)), 1)
        scaled = self.pg.transform.scale(part, (w, h))
        self.screen.set_clip(self.pg.Rect(CAMERA_PX, 0, MAP_PX, MAP_PX))
        self.screen.blit(scaled, (int(round(x0)), int(round(y0))))
        self.screen.set_clip(None)

    def _polyline(
        self, points: np.ndarray, colour: tuple[int, int, int], width: int, dots: bool = False
    ) -> None:
        pairs = self.world_to_screen(np.asarray(points)).tolist()
        if len(pairs) >= 2:
            self.pg.draw.lines(self.screen, colour, False, pairs, width)
        if dots:
            for x, y in pairs[1:]:
                self.pg.draw.circle(self.screen, colour, (round(x), round(y)), DOT_RADIUS)

    def _near(self, path: np.ndarray) -> np.ndarray:
        """The stretch of ``path`` around the view (a long path costs no drawing time)."""
        p = np.asarray(path)
        if len(p) < 3:
            return p
        inside = np.abs(p[:, :2] - self.centre).max(axis=1) <= self.map_span_m
        idx = np.flatnonzero(inside)
        if len(idx) == 0:
            return p[:0]
        return p[max(idx[0] - 1, 0) : idx[-1] + 2]

    def _draw_goals(self, frame: Frame) -> None:
        radius = max(int(frame.reach_radius * self.ppm), 3)
        for i, (x, y) in enumerate(self.world_to_screen(frame.goalpoints)):
            centre = (round(x), round(y))
            if i < frame.waypoint_index:
                self.pg.draw.circle(self.screen, (120, 60, 120), centre, radius, 1)
            elif i == frame.waypoint_index:
                self.pg.draw.circle(self.screen, GOAL_COLOUR, centre, radius)
            else:
                self.pg.draw.circle(self.screen, GOAL_COLOUR, centre, radius, 2)

    def _draw_robot(self, position: np.ndarray, yaw: float) -> None:
        # A 0.5 m × 0.4 m isoceles triangle (the Jackal is 0.5 m long), nose along yaw.
        c, s = math.cos(yaw), math.sin(yaw)
        body = np.array([[0.3, 0.0], [-0.2, 0.2], [-0.2, -0.2]])
        world = np.asarray(position)[:2] + body @ np.array([[c, s], [-s, c]])
        pts = [(float(x), float(y)) for x, y in self.world_to_screen(world)]
        self.pg.draw.polygon(self.screen, ROBOT_COLOUR, pts)
        self.pg.draw.polygon(self.screen, (0, 0, 0), pts, 1)

    def _draw_camera(self, camera: np.ndarray) -> None:
        cam = np.asarray(camera, np.uint8)
        surf = self.pg.surfarray.make_surface(np.ascontiguousarray(cam.transpose(2, 1, 0)))
        self.screen.blit(self.pg.transform.scale(surf, (CAMERA_PX, CAMERA_PX)), (0, 0))

    def _draw_hud(self, frame: Frame) -> None:
        pg, y = self.pg, CAMERA_PX + 8
        banner = frame.banner or ("TAKEOVER" if frame.takeover else "novice drives")
        colour = (200, 60, 30) if frame.takeover else (50, 110, 60)
        pg.draw.rect(self.screen, colour, pg.Rect(8, y, CAMERA_PX - 16, 30))
        self.screen.blit(self.big_font.render(banner, True, TEXT_COLOUR), (16, y + 5))
        y += 38
        for line in frame.hud:
            self.screen.blit(self.font.render(line, True, TEXT_COLOUR), (10, y))
            y += 18

    def pixel(self, xy: tuple[float, float]) -> tuple[int, int, int]:
        """The colour on screen at screen pixel ``xy`` (for tests and screenshots)."""
        c = self.screen.get_at((int(round(xy[0])), int(round(xy[1]))))
        return (c.r, c.g, c.b)

    def save(self, path: str) -> None:
        """Write the last drawn picture as PNG."""
        self.pg.image.save(self.screen, path)

    def close(self) -> None:
        """Close the window."""
        self.pg.display.quit()
