"""The sensor model every camera backend applies to its ideal images: texture, shading, noise.

A backend produces, per pixel, the true z-depth, the hit point in the hit actor's local frame, the
surface normal and the view ray. From those this module makes what the sensor reports:

  gray  = 255 * albedo(p_local) * (ambient + diffuse * max(0, n.l)) + N(0, gray_noise_sigma)
  depth = z + N(0, sigma(z)),  sigma(z) = depth_noise_sigma_m * (z / 1 m)^2
  depth = 0 where z is outside [near_m, far_m], where the view ray meets the surface more than
          grazing_dropout_deg off its normal, or at random with probability dropout_rate.

Missing depth keeps its gray value: a structured-light sensor still images intensity where it
cannot triangulate, so the gray image has no holes where the depth has.
"""

from __future__ import annotations

import math
import zlib
from dataclasses import dataclass

import numpy as np

# Texture wavelengths stay well above the ~1.1 mm pixel footprint at 0.8 m so that sampling at
# pixel centres (no anti-aliasing) does not alias into noise.
MIN_WAVELENGTH_M = 0.005
MAX_WAVELENGTH_M = 0.15


def depth_sigma(z, sigma_1m: float):
    """Depth noise standard deviation at z-depth z (metres)."""
    return sigma_1m * np.square(z)


@dataclass(frozen=True)
class Texture:
    """A procedural albedo modulation, a fixed function of the LOCAL surface point.

    Because it is evaluated in the actor's own frame the texture moves rigidly with the actor,
    which is what lets a feature tracker follow it. A product of two plane waves gives a
    checker-like blob pattern with corners; two more single waves break its periodicity.
    """

    k: np.ndarray  # (4, 3) wave vectors, rad/m
    phase: np.ndarray  # (4,)


    @classmethod
    def for_actor(cls, name: str, extent_m: float) -> "Texture":
        # Seeded by the name only, not the camera seed: the texture belongs to the object and must
        # look the same to every camera.
        rng = np.random.default_rng(zlib.crc32(name.encode()))
        lo = float(np.clip(extent_m / 12.0, MIN_WAVELENGTH_M, 0.03))
        hi = float(np.clip(extent_m / 3.0, 2.0 * lo, MAX_WAVELENGTH_M))
        wavelength = np.exp(rng.uniform(math.log(lo), math.log(hi), 4))
        dirs = rng.normal(size=(4, 3))
        dirs /= np.linalg.norm(dirs, axis=1, keepdims=True)
        k = (2.0 * np.pi / wavelength)[:, None] * dirs
        return cls(k.astype(np.float32), rng.uniform(0, 2 * np.pi, 4).astype(np.float32))

    def __call__(self, p_local) -> np.ndarray:
        """Texture value in [-1, 1] at local points given as rows x, y, z ((3, M) or 3 arrays)."""
        x, y, z = (np.asarray(c, np.float32) for c in p_local)
        # Written out, not k @ p: a BLAS matmul this size wakes OpenBLAS threads on other cores.
        s = [np.sin(x * k[0] + y * k[1] + z * k[2] + ph) for k, ph in zip(self.k, self.phase)]
        return 0.5 * s[0] * s[1] + 0.25 * (s[2] + s[3])


def lambert(n: np.ndarray, d_hat: np.ndarray, light: np.ndarray | None):
    """(n.l term, |cos| of the view angle) for unit normals n and unit view rays d_hat.

    Vectors are (3, M) rows x, y, z: numpy is slow on (M, 3) rows. light None is a headlight
    at the camera centre (l = -d_hat); else a unit direction towards the light in the same
    frame as n. Normals are flipped to face the camera first, so meshes with inconsistent
    winding still shade right.
    """
    ndot = n[0] * d_hat[0] + n[1] * d_hat[1] + n[2] * d_hat[2]
    cos_view = np.abs(ndot)
    if light is None:
        return cos_view, cos_view
    nl = n[0] * light[0] + n[1] * light[1] + n[2] * light[2]
    return np.maximum(0.0, -np.sign(ndot) * nl), cos_view


def shade(albedo: float, texture: Texture, p_local, lam, cfg) -> np.ndarray:
    """Noise-free gray level (float32, 0..255) of hit points; p_local is (3, M)."""
    a = albedo * (1.0 + cfg.texture_contrast * texture(p_local))
    g = 255.0 * np.clip(a, 0.0, 1.0) * (cfg.ambient + cfg.diffuse * lam)
    return np.minimum(g, 255.0).astype(np.float32, copy=False)


def measurable(z, cos_view, cfg) -> np.ndarray:
    """Where a hit yields a depth: inside the measuring range and not seen edge-on."""
    ok = (z >= cfg.near_m) & (z <= cfg.far_m)
    ok &= cos_view >= math.cos(math.radians(cfg.grazing_dropout_deg))
    return ok


class NoiseBank:
    """Precomputed standard normals and uniforms, read at a random offset for each frame.

    A frame needs two fresh normal draws (depth, gray) and one uniform draw (dropout) over 300k
    pixels: ~14 ms on one core, most of the frame budget. A bank of `frames` frames' worth
    (~10 MB at 640x480) read at a seeded random offset costs ~nothing: each pixel's noise is
    still i.i.d. within a frame, and consecutive frames read different (at worst shifted)
    stretches. The shift is the documented price; at sigma of a few gray levels a tracker cannot
    lock onto it. Everything is drawn from the camera's seeded Generator, so frames are a
    deterministic function of the seed and the call sequence.
    """

    def __init__(self, n: int, rng: np.random.Generator, frames: int = 4):
        self.n, self.rng = n, rng
        size = frames * n + 7919  # + a prime, so offsets are not tied to the image width
        self._normal = rng.standard_normal(size, dtype=np.float32)
        self._uniform = rng.random(size, dtype=np.float32)

    def _draw(self, bank: np.ndarray) -> np.ndarray:
        off = int(self.rng.integers(0, bank.size - self.n + 1))
        return bank[off:off + self.n]

    def normal(self) -> np.ndarray:
        return self._draw(self._normal)

    def uniform(self) -> np.ndarray:
        return self._draw(self._uniform)


def apply_sensor_model(z, gray, ok, cfg, bank: NoiseBank):
    """Turn flat (N,) float32 ideal images into the sensor's (depth float32, gray uint8).

    z: true z-depth (anything, inf included, where not ok); gray: noise-free gray level 0..255
    with the background filled in; ok: hit and measurable() there. Returns new arrays.
    """
    valid = ok
    if cfg.dropout_rate > 0:
        valid = ok & (bank.uniform() >= np.float32(cfg.dropout_rate))
    d = z
    if cfg.depth_noise_sigma_m > 0:
        with np.errstate(invalid="ignore", over="ignore"):  # inf z off `valid` is discarded
            d = z * z
            d *= np.float32(cfg.depth_noise_sigma_m)
            d *= bank.normal()
            d += z
    depth = np.where(valid, d, np.float32(0.0))
    g = np.multiply(bank.normal(), np.float32(cfg.gray_noise_sigma))
    g += gray
    g += np.float32(0.5)  # round to nearest on the cast below
    np.clip(g, 0.0, 255.0, out=g)
    return depth, g.astype(np.uint8)
