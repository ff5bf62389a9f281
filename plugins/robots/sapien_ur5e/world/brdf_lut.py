"""The BRDF lookup table of the renderer's specular term, made here rather than by the renderer.

SAPIEN's renderer computes its default split-sum BRDF table (512 x 512, in a compute shader) the
first time any camera renders; on Mesa's lavapipe, the CPU Vulkan driver, that takes about 6 s,
most of a run's start-up. A camera handed a ``BRDFLUT`` texture reads that one instead
(:func:`give_cameras_the_lut`). The table only weighs the environment map's specular reflection,
and the dining table has none (its cubemap is black), so the frames do not change by a single
pixel (``tests/test_world_env.py``); the table is still the right one (Karis' split-sum
integral of GGX with Schlick's Fresnel, importance-sampled), so a scene that adds an environment
map renders as it should. Computed once (about 0.4 s) and kept in the user's cache directory.
"""

from __future__ import annotations

import functools
import os
import tempfile
from pathlib import Path

import numpy as np

__all__ = ["LUT_SIZE", "brdf_lut", "compute_brdf_lut", "give_cameras_the_lut"]

LUT_SIZE = 128  # texels per side; the shader samples it with linear filtering
SAMPLES = 256  # importance samples per texel


FORMULA = 1  # bump when compute_brdf_lut changes: cached tables of another formula are not read


def cache_file(size: int = LUT_SIZE, samples: int = SAMPLES) -> Path | None:
    try:
        base = Path(os.environ.get("XDG_CACHE_HOME") or Path.home() / ".cache")
    except RuntimeError:  # no home directory
        return None
    return base / "tabletop-executive" / f"brdf_lut_v{FORMULA}_{size}x{samples}.npy"


@functools.lru_cache(maxsize=1)
def brdf_lut(size: int = LUT_SIZE, samples: int = SAMPLES) -> np.ndarray:
    """The table of :func:`compute_brdf_lut`, from the user's cache when it is there."""
    path = cache_file(size, samples)
    if path is not None:
        try:
            table = np.load(path)
            if table.shape == (size, size, 2) and table.dtype == np.float32:
                return table
        except (OSError, ValueError, EOFError):
            pass
    table = compute_brdf_lut(size, samples)
    if path is not None:
        _save(path, table)
    return table


def _save(path: Path, table: np.ndarray) -> None:
    """Write atomically, so two processes starting at once never read half a file; a read-only
    cache directory only means the table is computed every time."""
    temporary = None
    try:
        path.parent.mkdir(parents=True, exist_ok=True)
        with tempfile.NamedTemporaryFile(dir=path.parent, suffix=".npy", delete=False) as out:
            temporary = out.name
            np.save(out, table)
        os.replace(temporary, path)
    except OSError:
        if temporary is not None:
            Path(temporary).unlink(missing_ok=True)


def compute_brdf_lut(size: int = LUT_SIZE, samples: int = SAMPLES) -> np.ndarray:
    """(size, size, 2) float32: row = cos(normal, view), column = roughness, the split-sum scale
    and bias (A, B) so that the specular term is ``env * (F0 * A + B)``, as the shader reads it."""
    n_dot_v = (np.arange(size, dtype=np.float64) + 0.5) / size
    roughness = (np.arange(size, dtype=np.float64) + 0.5) / size
    k = np.arange(samples)
    bits = k.astype(np.uint32)  # Hammersley points: (k / S, radical inverse of k)
    bits = ((bits << 16) | (bits >> 16)) & 0xFFFFFFFF
    bits = ((bits & 0x55555555) << 1) | ((bits & 0xAAAAAAAA) >> 1)
    bits = ((bits & 0x33333333) << 2) | ((bits & 0xCCCCCCCC) >> 2)
    bits = ((bits & 0x0F0F0F0F) << 4) | ((bits & 0xF0F0F0F0) >> 4)
    bits = ((bits & 0x00FF00FF) << 8) | ((bits & 0xFF00FF00) >> 8)
    xi_x, xi_y = k / samples, bits.astype(np.float64) * 2.3283064365386963e-10

    a = (roughness ** 2)[None, :, None]  # GGX alpha per column
    phi = 2 * np.pi * xi_x[None, None, :]
    cos_theta = np.sqrt((1 - xi_y[None, None, :]) / (1 + (a * a - 1) * xi_y[None, None, :]))
    sin_theta = np.sqrt(1 - cos_theta ** 2)
    h = np.stack(np.broadcast_arrays(sin_theta * np.cos(phi), sin_theta * np.sin(phi), cos_theta), -1)
    v = np.stack([np.sqrt(1 - n_dot_v ** 2), np.zeros(size), n_dot_v], -1)[:, None, None, :]  # per row
    v_dot_h = np.sum(v * h, -1)
    l_z = 2 * v_dot_h * h[..., 2] - v[..., 2]
    n_dot_h, n_dot_l = h[..., 2], np.maximum(l_z, 0)
    nv = n_dot_v[:, None, None]
    kk = a / 2  # Smith-Schlick k for image-based lighting
    g = (nv / (nv * (1 - kk) + kk)) * (n_dot_l / (n_dot_l * (1 - kk) + kk))
    g_vis = np.where(l_z > 0, g * np.maximum(v_dot_h, 0) / np.maximum(n_dot_h * nv, 1e-12), 0.0)
    fc = (1 - np.maximum(v_dot_h, 0)) ** 5
    table = np.stack([np.mean((1 - fc) * g_vis, -1), np.mean(fc * g_vis, -1)], -1)
    return table.astype(np.float32)


def give_cameras_the_lut(env) -> None:
    """Hand every camera of a ManiSkill env (sensors and render cameras) the table, before it renders."""
    import sapien

    texture = sapien.render.RenderTexture(brdf_lut(), 2, "R32G32Sfloat", filter_mode="linear", address_mode="edge")
    cameras = list(getattr(env, "_sensors", {}).values()) + list(getattr(env, "_human_render_cameras", {}).values())
    for camera in cameras:
        for component in getattr(getattr(camera, "camera", None), "_render_cameras", []):
            component.set_texture("BRDFLUT", texture)
