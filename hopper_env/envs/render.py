"""Drawing the hopper: two links, the ground, the hop target and the contact force.

Frames are drawn with pygame (as Gymnasium's classic-control environments do), off
screen for ``rgb_array`` and in a window for ``human``.
"""

from __future__ import annotations

import math
import os
from typing import Any

import numpy as np

WIDTH, HEIGHT = 640, 400
# World window [m]: from 0.6 m behind the episode's start to 1.2 m ahead of it.
X_BACK, X_AHEAD, Y_LOW, Y_HIGH = 0.6, 1.2, -0.1, 1.28
FORCE_SCALE = 0.002  # m per N for the force arrow


class Renderer:
    """Draws frames of one hopper; `mode` is "rgb_array" or "human"."""

    def __init__(self, mode: str, fps: int) -> None:
        if mode not in ("rgb_array", "human"):
            raise ValueError(f"render_mode must be 'rgb_array' or 'human', got {mode!r}")
        if mode == "rgb_array":
            os.environ.setdefault("SDL_VIDEODRIVER", "dummy")
        os.environ.setdefault("SDL_AUDIODRIVER", "dummy")  # no sound card needed
        import pygame

        self.pg = pygame
        self.mode = mode
        self.fps = fps
        pygame.init()
        self.surface = pygame.Surface((WIDTH, HEIGHT))
        self.window = None
        self.clock = None
        self.font: Any = None  # pygame's default font, loaded at the first frame
        if mode == "human":
            pygame.display.init()
            self.window = pygame.display.set_mode((WIDTH, HEIGHT))
            self.clock = pygame.time.Clock()

    def draw(self, data: dict[str, Any], task: str, label: str | None = None) -> np.ndarray | None:
        """One frame, captioned with `label` (e.g. the policy's name), the task and its
        target, the episode time, and whether the foot is on the ground."""
        pg = self.pg
        s = data["state"]
        x0 = data["x_start"]
        scale = WIDTH / (X_BACK + X_AHEAD)

        def px(x: float, y: float) -> tuple[int, int]:
            return (
                round((x - x0 + X_BACK) * scale),
                round(HEIGHT - (y - Y_LOW) * HEIGHT / (Y_HIGH - Y_LOW)),
            )

        surf = self.surface
        surf.fill((245, 245, 240))
        ground = px(0.0, 0.0)[1]
        pg.draw.rect(surf, (200, 190, 170), pg.Rect(0, ground, WIDTH, HEIGHT - ground))
        pg.draw.line(surf, (90, 80, 60), (0, ground), (WIDTH, ground), 2)
        hop = task in ("hop", "hop_sequence")
        if hop:
            tx = px(x0 + data["target"], 0.0)[0]
            pg.draw.line(surf, (200, 40, 40), (tx, ground - 12), (tx, ground + 12), 3)
            sx = px(x0, 0.0)[0]
            pg.draw.line(surf, (120, 120, 120), (sx, ground - 6), (sx, ground + 6), 2)
        x, y, q1, q2 = s[0], s[1], s[2], s[3]
        knee = (x + data["l1"] * math.cos(q1), y + data["l1"] * math.sin(q1))
        head = (knee[0] + data["l2"] * math.cos(q1 + q2), knee[1] + data["l2"] * math.sin(q1 + q2))
        pg.draw.line(surf, (40, 70, 160), px(x, y), px(*knee), 7)
        pg.draw.line(surf, (40, 120, 200), px(*knee), px(*head), 9)
        pg.draw.circle(surf, (20, 20, 20), px(*knee), 6)
        pg.draw.circle(surf, (20, 20, 20), px(x, y), 5)
        fx, fy = data["contact_force"]
        if fy > 0:
            tip = (x + FORCE_SCALE * fx, y + FORCE_SCALE * fy)
            pg.draw.line(surf, (220, 120, 0), px(x, y), px(*tip), 3)
            pg.draw.circle(surf, (220, 120, 0), px(*tip), 3)
        target = f"LH = {data['target']:.2f} m" if hop else f"q2d = {data['target']:+.2f} rad"
        phase = "stance" if fy > 0 else "flight"
        name = {"hop_sequence": "HopSequence"}.get(task, task.capitalize())
        parts = [label, f"{name} {target}", f"t = {data['time']:.2f} s", phase]
        caption = "  ·  ".join(p for p in parts if p)
        if self.font is None:
            self.font = pg.font.Font(None, 22)
        surf.blit(self.font.render(caption, True, (30, 30, 30), (245, 245, 240)), (10, 8))
        if self.mode == "human":
            assert self.window is not None and self.clock is not None
            self.window.blit(surf, (0, 0))
            pg.event.pump()
            pg.display.flip()
            self.clock.tick(self.fps)
            return None
        return np.transpose(np.array(pg.surfarray.pixels3d(surf)), (1, 0, 2)).copy()

    def close(self) -> None:
        if self.window is not None:
            self.pg.display.quit()
            self.window = None
