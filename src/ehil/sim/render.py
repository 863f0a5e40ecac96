"""The camera picture of the pouring world, drawn with OpenCV.

A fixed side camera sees the cup in the gripper, the stream and the target on a
table. Everything a policy needs is in the picture (fill line, stream, tilt) and
nothing that leaks a label. Nuisances (lighting, background, camera jitter,
sensor noise) are drawn per episode from the world's seeded generator; the
video compression is added by the recorder.
"""

from __future__ import annotations

import math

import cv2
import numpy as np

from ehil.sim.geometry import ML
from ehil.vocabulary.video import jpeg_roundtrip

# BGR, as OpenCV draws.
CONTAINER_COLORS = {
    "black": (40, 40, 40), "green": (70, 165, 70), "pink": (190, 140, 235), "yellow": (60, 215, 235),
    "orange": (40, 140, 245), "blue": (205, 125, 45), "white": (238, 238, 238), "grey": (150, 150, 150),
}
DRINK_COLORS = {
    "brown": (35, 75, 130), "green": (80, 150, 95), "orange": (30, 135, 235), "black": (22, 24, 30),
    "milk": (235, 240, 245),
}


def bgr(color: str, named: dict) -> tuple[int, int, int]:
    """A scene's colour as OpenCV draws it: a catalogue name (``named``) or a drawn scene's "#rrggbb"."""
    if color.startswith("#") and len(color) == 7:
        r, g, b = (int(color[i:i + 2], 16) for i in (1, 3, 5))
        return (b, g, r)
    if color not in named:
        raise ValueError(f"colour {color!r}: neither a catalogue colour ({', '.join(named)}) nor #rrggbb")
    return named[color]


# The camera sees this window of the camera plane (metres): 4:3 like the paper's 640x480.
VIEW_X = (-0.16, 0.10)
VIEW_Y = (-0.015, 0.18)
NOISE_PAD = 16
PITCH = 0.3  # a horizontal circle's height-to-width ratio in the picture: the camera looks slightly down
SHIFT = 3  # sub-pixel bits for OpenCV's polygon drawing
ONE = 1 << SHIFT
# A drink film (about 0.3 mm) drains down a 5 cm wall in a few tenths of a second (falling-film speed
# g d^2 / 3 nu, about 0.3 m/s); draw the run-off that long after the overflow stops.
OVERFLOW_DRAIN_S = 0.3
VISIBLE_PUDDLE_ML = 0.02  # a smaller wet spot is under a millimetre across
# A real camera's pipeline (issue 38), each drawn per episode from these ranges when switched on:
MJPEG_QUALITY = (30, 50)  # a USB camera's MJPEG at 640x480 and 30 fps runs at libjpeg quality 30-60 over USB 2
EXPOSURE_SWING = (0.10, 0.20)  # auto-exposure hunting: brightness x (1 +- this), a sine ...
EXPOSURE_PERIOD_S = (2.0, 5.0)  # ... of this period (a webcam's AE settles in seconds, not frames)
NOISE_FACTOR = (2.0, 3.0)  # sensor noise this many times the episode's usual (1.5-4 levels): gain in dim light
FRAME_DELAY_STEPS = (1, 2)  # the frame the controller gets is 1-2 steps (40-80 ms) old: exposure, USB, decode


class Renderer:
    def __init__(self, world, resolution, rng: np.random.Generator):
        self.world = world
        self.w, self.h = resolution
        self.rng = rng
        pert = world.options.perturbations
        self.pert = pert
        # Per-episode nuisances.
        self.gain = rng.uniform(0.85, 1.12) * (rng.choice([0.6, 1.35]) if pert.lighting else 1.0)
        self.tint = np.clip(rng.normal(1.0, 0.12 if pert.lighting else 0.04, 3), 0.6, 1.4)
        self.noise_sigma = rng.uniform(1.5, 4.0)
        dx, dy = rng.normal(0.0, 0.003, 2)
        rot = rng.normal(0.0, 0.8)
        zoom = rng.normal(1.0, 0.02)
        if pert.camera_shift:
            dx += rng.choice([-1, 1]) * rng.uniform(0.015, 0.025)
            dy += rng.uniform(-0.01, 0.01)
            rot += rng.choice([-1, 1]) * rng.uniform(3.0, 5.0)
            zoom *= rng.uniform(0.85, 0.92)
        self.scale = self.w / (VIEW_X[1] - VIEW_X[0])
        base = np.array([[self.scale, 0.0, -VIEW_X[0] * self.scale], [0.0, -self.scale, VIEW_Y[1] * self.scale]])
        cam = cv2.getRotationMatrix2D((self.w / 2, self.h / 2), rot, zoom)
        cam[:, 2] += (dx * self.scale, -dy * self.scale)
        self.affine = cam @ np.vstack([base, [0, 0, 1]])
        self.px_per_m = self.scale * zoom
        scene = world.scene
        self.container_color = bgr(scene.color, CONTAINER_COLORS)
        self.drink_color = bgr(scene.drink_color, DRINK_COLORS)
        self.cup_color = (215, 205, 195)
        self.static = self._draw_static()
        # Sensor noise: a seeded bank of noise images, cut at a random offset per frame (cheaper than
        # drawing 3 values per pixel per frame, and just as unpredictable to a model).
        self.noise_rng = np.random.default_rng(rng.integers(1 << 63))
        bank = self.noise_rng.normal(0.0, self.noise_sigma, (4, self.h + NOISE_PAD, self.w + NOISE_PAD, 3))
        self.noise_bank = np.round(bank).astype(np.int16)
        self.gain_bgr = tuple(float(g) for g in self.gain * self.tint) + (0.0,)
        # The lighting as a per-channel lookup table: cv2.multiply by the gain, computed once on every
        # value 0..255, so a frame's lighting is cv2.LUT's table lookup (bit for bit the same pixels,
        # a tenth of the time of multiplying each frame).
        self.lighting_lut = cv2.multiply(np.repeat(np.arange(256, dtype=np.uint8)[:, None, None], 3, axis=2),
                                         self.gain_bgr).reshape(1, 256, 3)
        self.hand_start = rng.uniform(2.5, 5.0)
        self.occluder_start = rng.uniform(2.5, 5.0)
        # A puddle is not a perfect circle: each gets a seeded outline (two harmonics) and a sheen.
        self.puddle_shapes = rng.uniform(-1.0, 1.0, (16, 4))
        self._pipeline(rng, pert)

    def _pipeline(self, rng, pert) -> None:
        """The camera pipeline's degradations (``MJPEG_QUALITY`` ...), drawn after everything else and
        only when switched on, so an undisturbed frame of the same seed is the same picture."""
        self.jpeg_quality = int(rng.integers(MJPEG_QUALITY[0], MJPEG_QUALITY[1] + 1)) if pert.mjpeg else None
        self.exposure = ((float(rng.uniform(*EXPOSURE_SWING)), float(rng.uniform(*EXPOSURE_PERIOD_S)),
                          float(rng.uniform(0.0, 2 * math.pi))) if pert.auto_exposure else None)
        self.extra_noise = None
        if pert.sensor_noise:
            sigma = self.noise_sigma * (float(rng.uniform(*NOISE_FACTOR)) ** 2 - 1.0) ** 0.5  # the two add in quadrature
            gen = np.random.default_rng(rng.integers(1 << 63))
            self.extra_noise = (gen, np.round(gen.normal(0.0, sigma, (4, self.h + NOISE_PAD, self.w + NOISE_PAD, 3)))
                                .astype(np.int16))
        self.delay = int(rng.integers(FRAME_DELAY_STEPS[0], FRAME_DELAY_STEPS[1] + 1)) if pert.frame_delay else 0
        self.delayed: list[np.ndarray] = []

    # --- helpers ---------------------------------------------------------------------
    def px(self, pts) -> np.ndarray:
        """World points (n, 2) to fixed-point pixel coordinates for cv2 polygon calls."""
        p = np.asarray(pts, dtype=np.float64).reshape(-1, 2)
        uv = p @ self.affine[:, :2].T + self.affine[:, 2]
        return np.round(uv * ONE).astype(np.int32)

    def length(self, metres: float) -> int:
        return max(1, int(round(metres * self.px_per_m)))

    def _blend_poly(self, img, pts, color, alpha):
        """Fill a polygon with ``color`` at opacity ``alpha`` (only its bounding box is touched)."""
        p = self.px(pts)
        x0, y0 = np.maximum(p.min(axis=0) // ONE - 1, 0)
        x1, y1 = np.minimum(p.max(axis=0) // ONE + 2, (self.w, self.h))
        if x1 <= x0 or y1 <= y0:
            return
        roi = img[y0:y1, x0:x1]
        layer = roi.copy()
        cv2.fillPoly(layer, [p - np.array([x0, y0]) * ONE], color, cv2.LINE_AA, SHIFT)
        cv2.addWeighted(layer, alpha, roi, 1.0 - alpha, 0.0, dst=roi)

    # --- the static part: background, table, arm -----------------------------------
    def _draw_static(self) -> np.ndarray:
        rng = self.rng
        wall = rng.uniform(120, 225, 3)
        coarse = rng.normal(0.0, 1.0, (6, 8, 3))
        texture = cv2.resize(coarse, (self.w, self.h), interpolation=cv2.INTER_CUBIC)
        fine = cv2.resize(rng.normal(0.0, 1.0, (self.h // 4 + 1, self.w // 4 + 1, 3)), (self.w, self.h))
        img = np.clip(wall + 14.0 * texture + 5.0 * fine, 0, 255).astype(np.uint8)
        table = rng.uniform(60, 170, 3)
        top = [(VIEW_X[0] - 0.2, 0.0), (VIEW_X[1] + 0.2, 0.0), (VIEW_X[1] + 0.2, -0.2), (VIEW_X[0] - 0.2, -0.2)]
        cv2.fillPoly(img, [self.px(top)], tuple(float(c) for c in table), cv2.LINE_AA, SHIFT)
        edge = [(VIEW_X[0] - 0.2, 0.0), (VIEW_X[1] + 0.2, 0.0)]
        cv2.polylines(img, [self.px(edge)], False, tuple(float(c) * 0.7 for c in table), self.length(0.0015), cv2.LINE_AA, SHIFT)
        w = self.world
        rim_r = w.target.rim_radius
        if self.pert.plate:
            plate = [(-rim_r * 1.8, 0.0), (rim_r * 1.8, 0.0), (rim_r * 1.6, 0.006), (-rim_r * 1.6, 0.006)]
            cv2.fillPoly(img, [self.px(plate)], (230, 232, 228), cv2.LINE_AA, SHIFT)
        # The arm reaches the wrist from above; only the wrist rolls, so it is static.
        px, py = w.layout.pivot
        arm = [(px - 0.012, py), (px + 0.012, py), (px + 0.03, VIEW_Y[1] + 0.1), (px - 0.005, VIEW_Y[1] + 0.1)]
        cv2.fillPoly(img, [self.px(arm)], (95, 95, 100), cv2.LINE_AA, SHIFT)
        return img

    # --- per frame ------------------------------------------------------------------------
    def render(self) -> np.ndarray:
        img = self.static.copy()
        self._draw_puddles(img)
        self._draw_target(img)
        self._draw_overflow(img)
        self._draw_additions(img)
        self._draw_cup(img)
        self._draw_dribble(img)
        self._draw_stream(img)
        self._draw_disturbances(img)
        return self._camera(img)

    def _draw_target(self, img):
        w = self.world
        tgt = w.target
        base = w.layout.base
        prof = tgt.profile(20)
        hs, rs = prof[:, 0], prof[:, 1]
        outer = np.concatenate([np.stack([-rs - 0.002, hs + base], 1)[::-1], [[-rs[0] - 0.002, 0.0], [rs[0] + 0.002, 0.0]],
                                np.stack([rs + 0.002, hs + base], 1)])
        self._blend_poly(img, outer, self.container_color, 0.35)
        fill_h = tgt.fill_height(w.target_vol)
        if w.target_vol > 0.2 * ML and fill_h > 1e-4:
            fh = np.linspace(0.0, fill_h, 12)
            fr = np.array([tgt.radius(h) for h in fh])
            drink = np.concatenate([np.stack([-fr, fh + base], 1)[::-1], np.stack([fr, fh + base], 1)])
            self._blend_poly(img, drink, self.drink_color, 0.85)
            # The camera looks slightly down: the drink's surface is an ellipse at the fill height, as
            # wide as the container there (a bowl's surface grows fast as it fills), lit from above.
            r = tgt.radius(fill_h)
            lighter = tuple(min(255, int(ch * 1.3 + 30)) for ch in self.drink_color)
            self._blend_poly(img, ellipse(r, base + fill_h), lighter, 0.9)
        dark = tuple(int(ch * 0.6) for ch in self.container_color)
        wall_l = np.stack([-rs - 0.001, hs + base], 1)
        wall_r = np.stack([rs + 0.001, hs + base], 1)
        thick = self.length(0.002)
        cv2.polylines(img, [self.px(wall_l), self.px(wall_r), self.px([(-rs[0], 0.0), (rs[0], 0.0)])], False, dark, thick, cv2.LINE_AA, SHIFT)
        cv2.polylines(img, [self.px(ellipse(rs[-1] + 0.001, base + tgt.height))], True, dark, max(1, thick // 2),
                      cv2.LINE_AA, SHIFT)

    def _draw_additions(self, img):
        w = self.world
        for add, start in zip(w.options.additions, w.addition_start):
            if start is None:
                continue
            top = w.rim_height + 0.12
            x = 0.35 * w.target.rim_radius
            if start <= w.t < start + add.duration_s:
                if add.kind == "ice":
                    y = top - (top - w.surface_height) * (w.t - start) / add.duration_s
                    self._draw_ice(img, x, y, 2)
                else:
                    color = DRINK_COLORS["milk"] if add.kind == "milk" else self.drink_color
                    cv2.polylines(img, [self.px([(x, top), (x, w.surface_height)])], False, color, self.length(0.004), cv2.LINE_AA, SHIFT)
            elif add.kind == "ice" and w.t >= start + add.duration_s:
                n = max(1, int(add.volume_ml // 8))
                for i in range(n):
                    self._draw_ice(img, (i - (n - 1) / 2) * 0.012, w.surface_height + 0.002, 1)

    def _draw_ice(self, img, x, y, n):
        s = 0.005
        for i in range(n):
            cube = [(x - s + i * 0.011, y - s), (x + s + i * 0.011, y - s), (x + s + i * 0.011, y + s), (x - s + i * 0.011, y + s)]
            self._blend_poly(img, cube, (245, 240, 230), 0.75)

    def _draw_cup(self, img):
        w = self.world
        cup = w.cup
        r, hgt = cup.radius, cup.height
        body = [w.cup_to_world(u, v) for u, v in [(-r, 0.0), (r, 0.0), (r, hgt), (-r, hgt)]]
        self._blend_poly(img, body, self.cup_color, 0.4)
        if w.source > 0.2 * ML:
            lip_y = w.lip_position()[1]
            if w.source >= cup.holdable_volume(w.theta):
                level = lip_y
            else:
                level = lip_y - cup.level_below_lip(w.theta, w.source)
            poly = clip_below(np.array(body), level)
            if len(poly) >= 3:
                self._blend_poly(img, poly, self.drink_color, 0.85)
        outline = self.px(body)
        cv2.polylines(img, [outline[[3, 0, 1, 2]]], False, (120, 115, 110), self.length(0.0015), cv2.LINE_AA, SHIFT)
        # Gripper fingers on either side of the cup at the grip height.
        gh = w.layout.grip_height
        for side in (-1, 1):
            u0 = side * r
            finger = [w.cup_to_world(u0, gh - 0.012), w.cup_to_world(u0 + side * 0.008, gh - 0.012),
                      w.cup_to_world(u0 + side * 0.008, gh + 0.012), w.cup_to_world(u0, gh + 0.012)]
            cv2.fillPoly(img, [self.px(finger)], (60, 60, 65), cv2.LINE_AA, SHIFT)
        hub = [w.cup_to_world(u, v) for u, v in [(-r - 0.008, gh + 0.012), (r + 0.008, gh + 0.012), (r + 0.008, gh + 0.02), (-r - 0.008, gh + 0.02)]]
        cv2.fillPoly(img, [self.px(hub)], (75, 75, 80), cv2.LINE_AA, SHIFT)

    def _draw_stream(self, img):
        """The jet on its ballistic path: the part that lands in the target ends at the drink's surface,
        the part that misses falls past the rim to the table."""
        w = self.world
        if w.stream is None:
            return
        lx, ly, vx, vy, flow, inside = w.stream
        for share, end_y in ((inside, w.surface_height), (1.0 - inside, 0.0)):
            if share <= 0.02:
                continue
            t_end, _ = w._trajectory(vx, vy, lx, ly, min(end_y, ly))
            ts = np.linspace(0.0, t_end, 10)
            xs = lx + vx * ts
            ys = ly + vy * ts - 0.5 * 9.81 * ts * ts
            speed = np.hypot(vx, vy - 9.81 * ts)
            # Width from continuity: the jet thins as it speeds up (a sheet no wider than the lip at first).
            width = np.minimum(2.0 * np.sqrt(share * flow / (math.pi * np.maximum(speed, 0.3))), 0.012)
            pts = self.px(np.stack([xs, ys], 1))
            for i in range(len(ts) - 1):
                cv2.line(img, tuple(pts[i]), tuple(pts[i + 1]), self.drink_color, self.length(1.4 * width[i]),
                         cv2.LINE_AA, SHIFT)

    def _draw_puddles(self, img):
        """Spilled drink on the table, as wide as its volume makes a puddle of the world's puddle depth;
        the front half of it (the table lies in front of the things standing on it)."""
        w = self.world
        depth = w.physics.puddle_depth_mm * 1e-3
        phi = np.linspace(math.pi, 2 * math.pi, 25)
        for i, p in enumerate(w.puddles):
            if p.volume < VISIBLE_PUDDLE_ML * ML:
                continue
            r = p.radius(depth)
            a2, b2, a3, b3 = self.puddle_shapes[i % len(self.puddle_shapes)]
            rr = r * (1.0 + 0.12 * a2 * np.cos(2 * phi + 3 * b2) + 0.08 * a3 * np.cos(3 * phi + 3 * b3))
            front = np.stack([p.x + rr * np.cos(phi), PITCH * rr * np.sin(phi)], 1)
            self._blend_poly(img, front, self.drink_color, 0.8)
            sheen = tuple(min(255, int(ch * 1.25 + 25)) for ch in self.drink_color)
            t = np.linspace(0.0, 2 * math.pi, 16, endpoint=False)
            glint = np.stack([p.x + 0.45 * r * np.cos(t), PITCH * r * (0.25 * np.sin(t) - 0.5)], 1)
            self._blend_poly(img, glint, sheen, 0.3)

    def _draw_overflow(self, img):
        """Drink running over the target's rim and down its outside, while it overflows and for the
        film's drainage time after."""
        w = self.world
        if w.t - w.last_overflow_t > OVERFLOW_DRAIN_S:
            return
        prof = w.target.profile(12)
        for side in (-1.0, 1.0):
            pts = np.stack([side * (prof[:, 1] + 0.0035), prof[:, 0] + w.layout.base], 1)
            pts = np.concatenate([pts, [[side * (prof[0, 1] + 0.0035), 0.0]]])
            cv2.polylines(img, [self.px(pts)], False, self.drink_color, self.length(0.0025), cv2.LINE_AA, SHIFT)

    def _draw_dribble(self, img):
        """The teapot effect: drink running from the lip down the cup's outside and dripping from its
        lowest point."""
        w = self.world
        if w.t - w.last_dribble_t > 2.0 / w.physics.fps or w.dribble_from is None:
            return
        r, hgt = w.cup.radius, w.cup.height
        run = [w.cup_to_world(r + 0.0015, v) for v in np.linspace(hgt, 0.0, 8)]
        cv2.polylines(img, [self.px(run)], False, self.drink_color, self.length(0.0018), cv2.LINE_AA, SHIFT)
        x0, y0 = w.dribble_from
        fall = max(y0, 1e-3)
        for k in range(3):  # drops strung below the corner, moving down with time
            y = y0 - fall * ((w.t * 4.0 + k / 3.0) % 1.0)
            cv2.circle(img, tuple(self.px([(x0, y)])[0]), self.length(0.0015) * ONE, self.drink_color, -1,
                       cv2.LINE_AA, SHIFT)

    def _draw_disturbances(self, img):
        w = self.world
        t = w.t
        rim = w.rim_height
        if self.pert.stirring_stick:
            x = 0.6 * w.target.rim_radius * math.sin(2 * math.pi * 0.7 * t)
            cv2.line(img, tuple(self.px([(x * 0.5 + 0.03, rim + 0.09)])[0]), tuple(self.px([(x, w.layout.base + 0.005)])[0]),
                     (150, 190, 215), self.length(0.004), cv2.LINE_AA, SHIFT)
        if self.pert.hand:
            # Enters from the right, hovers near the target, withdraws.
            k = np.clip(min(t - self.hand_start, self.hand_start + 4.0 - t), 0.0, 1.0)
            if k > 0:
                x0 = VIEW_X[1] + 0.02 - k * 0.07
                y0 = rim + 0.02
                palm = [(x0, y0 - 0.02), (x0 + 0.1, y0 - 0.025), (x0 + 0.1, y0 + 0.03), (x0, y0 + 0.025)]
                cv2.fillPoly(img, [self.px(palm)], (120, 160, 210), cv2.LINE_AA, SHIFT)
                for j in range(4):
                    fy = y0 - 0.015 + j * 0.012
                    cv2.line(img, tuple(self.px([(x0, fy)])[0]), tuple(self.px([(x0 - 0.03, fy + 0.002)])[0]),
                             (120, 160, 210), self.length(0.008), cv2.LINE_AA, SHIFT)
        if self.pert.occluder:
            k = np.clip((t - self.occluder_start) / 1.5, 0.0, 1.0)
            if k > 0:
                x0 = VIEW_X[1] + 0.01 - k * 0.09
                big = [(x0, -0.01), (x0 + 0.12, -0.01), (x0 + 0.12, rim + 0.08), (x0, rim + 0.08)]
                self._blend_poly(img, big, (205, 210, 215), 0.8)

    def _camera(self, img) -> np.ndarray:
        lit = cv2.LUT(img, self.lighting_lut)  # lighting level and colour, saturating (cv2.multiply's)
        if self.exposure is not None:  # auto-exposure hunting: the whole frame brighter, then darker
            swing, period, phase = self.exposure
            lit = cv2.convertScaleAbs(lit, alpha=1.0 + swing * math.sin(2 * math.pi * self.world.t / period + phase))
        k, dy, dx = self.noise_rng.integers(0, (4, NOISE_PAD, NOISE_PAD))
        noise = self.noise_bank[k, dy:dy + self.h, dx:dx + self.w]
        frame = cv2.add(lit, noise, dtype=cv2.CV_8U)
        if self.extra_noise is not None:
            gen, bank = self.extra_noise
            k, dy, dx = gen.integers(0, (4, NOISE_PAD, NOISE_PAD))
            frame = cv2.add(frame, bank[k, dy:dy + self.h, dx:dx + self.w], dtype=cv2.CV_8U)
        if self.jpeg_quality is not None:  # compressed on the camera, decoded on the host
            frame = jpeg_roundtrip(frame, self.jpeg_quality)
        if self.delay:  # the controller gets the frame taken `delay` steps ago (the first, until there is one)
            self.delayed.append(frame)
            if len(self.delayed) > self.delay + 1:
                self.delayed.pop(0)
            frame = self.delayed[0]
        return frame


def ellipse(r: float, y: float, n: int = 28) -> np.ndarray:
    """A horizontal circle of radius r at height y, as the slightly-downward camera sees it."""
    t = np.linspace(0.0, 2 * math.pi, n, endpoint=False)
    return np.stack([r * np.cos(t), y + PITCH * r * np.sin(t)], 1)


def clip_below(poly: np.ndarray, level: float) -> np.ndarray:
    """Sutherland-Hodgman clip of a convex polygon to the half-plane y <= level."""
    out = []
    n = len(poly)
    for i in range(n):
        a, b = poly[i], poly[(i + 1) % n]
        ina, inb = a[1] <= level, b[1] <= level
        if ina:
            out.append(a)
        if ina != inb:
            t = (level - a[1]) / (b[1] - a[1])
            out.append(a + t * (b - a))
    return np.array(out)
