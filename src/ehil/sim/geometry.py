"""Container geometry: fill volume V(h) and fill height h(V) for the target shapes,
and the tilted source cup's pouring tables V_s(theta), A_s(theta).

Lengths are metres and volumes cubic metres inside the physics; scenes and
reports use cm and ml (``ML = 1e-6`` m^3).
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from functools import lru_cache

import numpy as np

ML = 1e-6  # one millilitre in m^3
CM = 1e-2


@dataclass(frozen=True)
class Container:
    """Axisymmetric open container standing on its base; ``height`` is the wall height."""

    height: float

    def volume(self, h: float) -> float:  # V(h)
        raise NotImplementedError

    def fill_height(self, v: float) -> float:  # h(V)
        raise NotImplementedError

    def radius(self, h: float) -> float:
        """Inner radius of the wall at height ``h`` above the inner bottom."""
        raise NotImplementedError

    @property
    def capacity(self) -> float:
        return self.volume(self.height)

    @property
    def rim_radius(self) -> float:
        return self.radius(self.height)

    def profile(self, n: int = 24) -> np.ndarray:
        """(n, 2) array of (h, r(h)) from the bottom to the rim, for drawing."""
        hs = np.linspace(0.0, self.height, n)
        return np.stack([hs, [self.radius(h) for h in hs]], axis=1)


@dataclass(frozen=True)
class Cylinder(Container):
    r: float = 0.035

    def volume(self, h: float) -> float:
        return math.pi * self.r**2 * min(max(h, 0.0), self.height)

    def fill_height(self, v: float) -> float:
        return min(max(v, 0.0) / (math.pi * self.r**2), self.height)

    def radius(self, h: float) -> float:
        return self.r


@dataclass(frozen=True)
class Frustum(Container):
    """Cone (frustum) widening upwards: r(h) = r0 + k h."""

    r0: float = 0.02
    r_top: float = 0.035

    @property
    def k(self) -> float:
        return (self.r_top - self.r0) / self.height

    def volume(self, h: float) -> float:
        h = min(max(h, 0.0), self.height)
        k = self.k
        if abs(k) < 1e-12:
            return math.pi * self.r0**2 * h
        return math.pi / (3 * k) * ((self.r0 + k * h) ** 3 - self.r0**3)

    def fill_height(self, v: float) -> float:
        v = min(max(v, 0.0), self.capacity)
        k = self.k
        if abs(k) < 1e-12:
            return v / (math.pi * self.r0**2)
        return ((3 * k * v / math.pi + self.r0**3) ** (1 / 3) - self.r0) / k

    def radius(self, h: float) -> float:
        return self.r0 + self.k * min(max(h, 0.0), self.height)


@dataclass(frozen=True)
class Bowl(Container):
    """Spherical cap of rim radius ``a`` and depth ``height``."""

    a: float = 0.045

    @property
    def sphere_radius(self) -> float:
        return (self.a**2 + self.height**2) / (2 * self.height)

    def volume(self, h: float) -> float:
        h = min(max(h, 0.0), self.height)
        return math.pi * h * h * (3 * self.sphere_radius - h) / 3

    def fill_height(self, v: float) -> float:
        # With h = Rs (1 + u) the cap volume gives the depressed cubic
        # u^3 - 3u + (3V / (pi Rs^3) - 2) = 0; its root in [-1, 0] is the trigonometric one below.
        v = min(max(v, 0.0), self.capacity)
        rs = self.sphere_radius
        c = min(max(1.0 - 3.0 * v / (2.0 * math.pi * rs**3), -1.0), 1.0)
        h = rs * (1.0 + 2.0 * math.cos(math.acos(c) / 3.0 - 2.0 * math.pi / 3.0))
        return min(max(h, 0.0), self.height)

    def radius(self, h: float) -> float:
        h = min(max(h, 0.0), self.height)
        rs = self.sphere_radius
        return math.sqrt(max(rs * rs - (rs - h) ** 2, 0.0))


def make_container(shape: str, dims_cm: dict) -> Container:
    """Build a target container from a scene entry (dimensions in cm)."""
    d = {k: float(v) * CM for k, v in dims_cm.items()}
    if shape == "cylinder":
        return Cylinder(height=d["height"], r=d["radius"])
    if shape == "cone":
        return Frustum(height=d["height"], r0=d["r_bottom"], r_top=d["r_top"])
    if shape == "bowl":
        return Bowl(height=d["height"], a=d["rim_radius"])
    raise ValueError(f"unknown container shape {shape!r} (expected cylinder, cone or bowl)")


@dataclass(frozen=True)
class SourceCup:
    """Cylindrical cup held by the gripper, tilted about the wrist roll axis.

    The pouring tables follow Kennedy et al. (2019): V_s(theta) is the volume the
    cup holds below the horizontal plane through its lip, A_s(theta) the area of
    that free surface. Both are tabulated on a 0.5 degree grid and interpolated.
    """

    radius: float = 0.035
    height: float = 0.11
    grid_deg: float = 0.5

    @property
    def capacity(self) -> float:
        return math.pi * self.radius**2 * self.height

    @property
    def _tables(self) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        return _pouring_tables(self.radius, self.height, self.grid_deg)

    def holdable_volume(self, theta: float) -> float:
        """V_s(theta) in m^3."""
        th, vol, _ = self._tables
        return float(np.interp(theta, th, vol))

    def surface_area(self, theta: float) -> float:
        """A_s(theta) in m^2."""
        th, _, area = self._tables
        return float(np.interp(theta, th, area))

    def critical_angle(self, volume: float) -> float:
        """theta_c with V_s(theta_c) = volume (radians)."""
        th, vol, _ = self._tables
        # vol decreases with theta: interpolate on the reversed arrays.
        return float(np.interp(volume, vol[::-1], th[::-1]))

    def dvol_dtheta(self, theta: float) -> float:
        """-dV_s/dtheta (m^3 per rad, positive): how much excess one radian of tilt releases."""
        eps = math.radians(0.5)
        return (self.holdable_volume(max(theta - eps, 0.0)) - self.holdable_volume(theta + eps)) / (2 * eps)

    @property
    def _level_table(self) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        return _level_tables(self.radius, self.height)

    def level_below_lip(self, theta: float, volume: float) -> float:
        """How far (vertically, m) the free surface lies below the lip when the cup holds ``volume``;
        negative when the surface stands above the lip (the head over it, the cup's mouth bounding it)."""
        thetas, depths, vol = self._level_table
        i = int(np.clip(np.searchsorted(thetas, theta), 1, len(thetas) - 1))
        w = (theta - thetas[i - 1]) / (thetas[i] - thetas[i - 1])
        row = (1 - w) * vol[i - 1] + w * vol[i]
        return float(np.interp(volume, row[::-1], depths[::-1]))


@lru_cache(maxsize=8)
def _pouring_tables(radius: float, height: float, grid_deg: float) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """V_s(theta) and A_s(theta) on a ``grid_deg`` grid (computed once per cup size)."""
    thetas = np.deg2rad(np.arange(0.0, 90.0 + 1e-9, grid_deg))
    thetas[-1] = np.deg2rad(89.99)
    # Column integral over the cup's diameter: at offset x from the axis the
    # liquid column below the lip plane is z_c(x) = H - (R - x) tan(theta).
    x = np.linspace(-radius, radius, 801)
    chord = 2.0 * np.sqrt(np.maximum(radius**2 - x**2, 0.0))
    dx = x[1] - x[0]
    tan = np.tan(thetas)[:, None]
    zc = height - (radius - x[None, :]) * tan
    vol = (np.clip(zc, 0.0, height) * chord).sum(axis=1) * dx
    wet = ((zc > 0.0) & (zc < height + 1e-12)) * chord
    area = wet.sum(axis=1) * dx / np.cos(thetas)
    vol[0] = math.pi * radius**2 * height
    area[0] = math.pi * radius**2
    # Lying on its side (90 deg) the cup holds nothing below its lip's plane: it can empty.
    thetas[-1], vol[-1] = math.pi / 2, 0.0
    return thetas, vol, np.maximum(area, 1e-6)


@lru_cache(maxsize=8)
def _level_tables(radius: float, height: float) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Volume below a level d under the lip (d < 0: above it), for each tilt: vol[i, j] at theta_i, d_j.
    Fine (0.1 mm) within 2 cm of the lip, where heads and the approach to the critical angle live."""
    thetas = np.deg2rad(np.arange(0.0, 90.0 + 1e-9, 2.0))
    thetas[-1] = np.deg2rad(89.9)
    far = height + 2 * radius
    depths = np.unique(np.concatenate([np.linspace(-far, -0.02, 40), np.linspace(-0.02, 0.02, 401),
                                       np.linspace(0.02, far, 120)]))
    x = np.linspace(-radius, radius, 121)
    chord = 2.0 * np.sqrt(np.maximum(radius**2 - x**2, 0.0))
    dx = x[1] - x[0]
    th = thetas[:, None, None]
    zc = height - (radius - x[None, None, :]) * np.tan(th) - depths[None, :, None] / np.cos(th)
    vol = (np.clip(zc, 0.0, height) * chord).sum(axis=2) * dx
    return thetas, depths, vol
