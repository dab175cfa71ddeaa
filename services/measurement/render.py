"""Software renderer of the simulated sensors: z-buffer rasterisation of a :class:`Scene` with numpy.

One pass rasterises the scene's triangles (perspective-correct depth, near-plane clipping), its curves
and points into a depth buffer and an owner buffer; the optical image (flat Lambert shading under a
fixed sun, sky gradient, chequered ground at ``up = 0``) and the thermal image (a temperature map in °C
coloured with a fixed scale) are both derived from those buffers. :meth:`Frame.visible` tells which
3D points the camera sees: inside the image, in front, and not hidden behind something nearer.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from pathlib import Path

import numpy as np
from numpy.typing import ArrayLike, NDArray

from services.measurement.camera import CameraIntrinsics, CameraPose
from services.measurement.scene import Scene

__all__ = ["THERMAL_SCALE_C", "Frame", "Renderer", "colour_scale", "save_png"]

FloatArray = NDArray[np.float64]

NEAR_M = 0.05
"""Near clipping distance (m)."""
THERMAL_SCALE_C = (0.0, 50.0)
"""Temperatures mapped onto the thermal colour scale (°C); outside values saturate."""
_SUN_ENU = np.array([0.4, -0.5, 0.77]) / np.linalg.norm([0.4, -0.5, 0.77])
_SKY_C = -20.0
_GROUND_C = 18.0
_GROUND_TILE_M = 5.0
_GROUND_RGB = np.array([[0.36, 0.49, 0.26], [0.42, 0.55, 0.30]])  # dark, light tiles
_HORIZON_RGB = np.array([0.78, 0.85, 0.95])


@dataclass(frozen=True)
class Frame:
    """One rendering: ``depth_m (H, W)`` along the optical axis (``inf`` where nothing), ``owner (H, W)``
    (index into the scene's triangles, then segments, then points; -1 ground, -2 sky), and the pose."""

    intrinsics: CameraIntrinsics
    pose: CameraPose
    depth_m: FloatArray
    owner: NDArray[np.int64]
    normal_dot_sun: FloatArray
    base_colour: FloatArray
    base_temperature_c: FloatArray

    @property
    def rgb(self) -> NDArray[np.uint8]:
        """The optical image ``(H, W, 3)``."""
        shade = 0.35 + 0.65 * self.normal_dot_sun
        img = self.base_colour * shade[..., None]
        return np.clip(img * 255.0 + 0.5, 0, 255).astype(np.uint8)

    @property
    def temperature_c(self) -> FloatArray:
        """The thermal image: apparent surface temperature ``(H, W)`` (°C), sunlit faces warmer."""
        gain = np.where(self.owner >= 0, 8.0 * self.normal_dot_sun, 0.0)
        return self.base_temperature_c + gain

    def thermal_rgb(self, scale_c: tuple[float, float] = THERMAL_SCALE_C) -> NDArray[np.uint8]:
        """The thermal image coloured with :func:`colour_scale` over ``scale_c`` (°C)."""
        return colour_scale(self.temperature_c, scale_c)

    def visible(
        self, points_enu_m: ArrayLike, *, tolerance_m: float = 0.15, relative: float = 0.02
    ) -> NDArray[np.bool_]:
        """Which of the points ``(N, 3)`` the camera sees (in frame, in front, not occluded)."""
        p = np.atleast_2d(np.asarray(points_enu_m, dtype=float))
        if len(p) == 0:
            return np.zeros(0, dtype=bool)
        cam = self.pose.enu_to_cam(p)
        z = cam[:, 2]
        front = z > NEAR_M
        uv = np.full((len(p), 2), -1.0)
        uv[front] = self.intrinsics.project(cam[front])
        w, h = self.intrinsics.width_px, self.intrinsics.height_px
        inside = front & (uv[:, 0] >= 0) & (uv[:, 0] < w) & (uv[:, 1] >= 0) & (uv[:, 1] < h)
        out = np.zeros(len(p), dtype=bool)
        i = np.clip(np.floor(uv[:, 0]).astype(int), 0, w - 1)
        j = np.clip(np.floor(uv[:, 1]).astype(int), 0, h - 1)
        surface = self.depth_m[j, i]
        out[inside] = z[inside] <= surface[inside] * (1.0 + relative) + tolerance_m
        return out


def colour_scale(values: ArrayLike, scale: tuple[float, float]) -> NDArray[np.uint8]:
    """Map values onto the 'inferno' colour scale between ``scale[0]`` and ``scale[1]``: ``(..., 3)`` RGB."""
    from matplotlib import colormaps  # imported here: only thermal images need it

    lo, hi = scale
    v = (np.asarray(values, dtype=float) - lo) / (hi - lo)
    rgba = colormaps["inferno"](np.clip(v, 0.0, 1.0))
    return (rgba[..., :3] * 255.0 + 0.5).astype(np.uint8)


def save_png(path: Path, image: NDArray[np.uint8]) -> Path:
    """Write an RGB or grey image as PNG (via a temporary file, so a reader never sees half of it)."""
    from PIL import Image

    path.parent.mkdir(parents=True, exist_ok=True)
    tmp = path.with_name(path.name + ".tmp")
    Image.fromarray(np.ascontiguousarray(image)).save(tmp, format="PNG")
    tmp.replace(path)
    return path


def _clip_near(tri: FloatArray) -> list[FloatArray]:
    """Clip one camera-frame triangle ``(3, 3)`` against ``z = NEAR_M``: 0, 1 or 2 triangles."""
    poly: list[FloatArray] = []
    for k in range(3):
        a, b = tri[k], tri[(k + 1) % 3]
        a_in, b_in = a[2] >= NEAR_M, b[2] >= NEAR_M
        if a_in:
            poly.append(a)
        if a_in != b_in:
            s = (NEAR_M - a[2]) / (b[2] - a[2])
            poly.append(a + s * (b - a))
    return [np.array([poly[0], poly[k], poly[k + 1]]) for k in range(1, len(poly) - 1)]


class Renderer:
    """Renders a :class:`Scene` for camera poses; holds the per-scene arrays, stateless per frame."""

    def __init__(self, scene: Scene) -> None:
        self.scene = scene
        normals = scene.normals
        self._normals = normals
        self._tri_dot = np.abs(normals @ _SUN_ENU)
        n_t, n_s, n_p = len(scene.triangles_enu_m), len(scene.segments_enu_m), len(scene.points_enu_m)
        self._n = (n_t, n_s, n_p)
        self._colours = np.vstack(
            [scene.triangle_colours, scene.segment_colours, scene.point_colours]
        ).reshape(-1, 3)
        self._temps = np.concatenate(
            [scene.triangle_temperatures_c, scene.segment_temperatures_c, scene.point_temperatures_c]
        )
        self._dots = np.concatenate([self._tri_dot, np.full(n_s, 0.7), np.full(n_p, 0.7)])
        # lookup tables indexed by owner + 2: sky, ground, then the scene's items
        self._ctab = np.vstack([np.zeros((2, 3)), self._colours])
        self._ttab = np.concatenate([[_SKY_C, _GROUND_C], self._temps])
        self._dtab = np.concatenate([[1.0, _SUN_ENU[2]], self._dots])
        self._ray_cache: dict[CameraIntrinsics, FloatArray] = {}
        self._solid = scene.triangle_solid if scene.triangle_solid is not None else np.zeros(n_t, dtype=bool)

    def render(self, intrinsics: CameraIntrinsics, pose: CameraPose) -> Frame:
        """Rasterise the scene seen from ``pose`` with ``intrinsics``."""
        w, h = intrinsics.width_px, intrinsics.height_px
        depth = np.full((h, w), np.inf)
        owner = np.full((h, w), -2, dtype=np.int64)
        rot = pose.rotation_enu_to_cam
        origin = np.asarray(pose.position_enu_m, dtype=float)
        self._ground(intrinsics, rot, origin, depth, owner)
        n_t, n_s, _ = self._n
        if n_t:
            tris = self.scene.triangles_enu_m
            # closed solids are wound outward: their faces turned away from the camera are hidden
            away = self._solid & (np.einsum("tk,tk->t", self._normals, tris.mean(axis=1) - origin) > 0.0)
            self._triangles((tris - origin) @ rot.T, intrinsics, depth, owner, ~away)
        if n_s:
            self._segments((self.scene.segments_enu_m - origin) @ rot.T, intrinsics, depth, owner, n_t)
        if len(self.scene.points_enu_m):
            self._points((self.scene.points_enu_m - origin) @ rot.T, intrinsics, depth, owner, n_t + n_s)
        return self._compose(intrinsics, pose, rot, origin, depth, owner)

    # -------------------------------------------------------------------------------- passes

    def _ground(
        self,
        k: CameraIntrinsics,
        rot: FloatArray,
        origin: FloatArray,
        depth: FloatArray,
        owner: NDArray[np.int64],
    ) -> None:
        if origin[2] <= 0.0:
            return
        rays_enu = self._rays(k) @ rot  # (H, W, 3): R^T applied row-wise
        dz = rays_enu[..., 2]
        hit = dz < -1e-9
        t = np.where(hit, -origin[2] / np.where(hit, dz, -1.0), np.inf)  # camera z = 1 per unit t
        hit &= t < 5000.0
        depth[hit] = t[hit]
        owner[hit] = -1

    def _triangles(
        self,
        cam: FloatArray,
        k: CameraIntrinsics,
        depth: FloatArray,
        owner: NDArray[np.int64],
        drawn: NDArray[np.bool_],
    ) -> None:
        z = cam[:, :, 2]
        front = drawn & np.all(z >= NEAR_M, axis=1)
        partial = drawn & ~front & np.any(z >= NEAR_M, axis=1)
        tris = [cam[front]]
        ids = [np.flatnonzero(front)]
        for i in np.flatnonzero(partial):
            pieces = _clip_near(cam[i])
            if pieces:
                tris.append(np.array(pieces))
                ids.append(np.full(len(pieces), i))
        allc = np.concatenate(tris)
        allid = np.concatenate(ids)
        if len(allc) == 0:
            return
        zz = allc[:, :, 2]
        u = k.fx_px * allc[:, :, 0] / zz + k.cx_px
        v = k.fy_px * allc[:, :, 1] / zz + k.cy_px
        w, h = k.width_px, k.height_px
        x0 = np.maximum(0, np.floor(u.min(axis=1) - 0.5).astype(np.int64))
        x1 = np.minimum(w, np.ceil(u.max(axis=1) + 0.5).astype(np.int64))
        y0 = np.maximum(0, np.floor(v.min(axis=1) - 0.5).astype(np.int64))
        y1 = np.minimum(h, np.ceil(v.max(axis=1) + 0.5).astype(np.int64))
        area = (u[:, 1] - u[:, 0]) * (v[:, 2] - v[:, 0]) - (v[:, 1] - v[:, 0]) * (u[:, 2] - u[:, 0])
        keep = np.flatnonzero((x1 > x0) & (y1 > y0) & (np.abs(area) > 1e-12))
        inv_z = 1.0 / zz
        for t in keep:
            xs = np.arange(x0[t], x1[t]) + 0.5
            ys = np.arange(y0[t], y1[t]) + 0.5
            px = xs[None, :]
            py = ys[:, None]
            ut, vt = u[t], v[t]
            b0 = ((ut[1] - px) * (vt[2] - py) - (vt[1] - py) * (ut[2] - px)) / area[t]
            b1 = ((ut[2] - px) * (vt[0] - py) - (vt[2] - py) * (ut[0] - px)) / area[t]
            b2 = 1.0 - b0 - b1
            inside = (b0 >= 0) & (b1 >= 0) & (b2 >= 0)
            if not inside.any():
                continue
            d = 1.0 / (b0 * inv_z[t, 0] + b1 * inv_z[t, 1] + b2 * inv_z[t, 2])
            win = depth[y0[t] : y1[t], x0[t] : x1[t]]
            closer = inside & (d < win)
            win[closer] = d[closer]
            owner[y0[t] : y1[t], x0[t] : x1[t]][closer] = allid[t]

    def _splat(
        self,
        cam: FloatArray,
        ids: NDArray[np.int64],
        k: CameraIntrinsics,
        depth: FloatArray,
        owner: NDArray[np.int64],
        radius_px: int,
    ) -> None:
        if len(cam) == 0:
            return
        uv = k.project(cam)
        z = cam[:, 2]
        for di in range(-radius_px, radius_px + 1):
            for dj in range(-radius_px, radius_px + 1):
                i = np.floor(uv[:, 0]).astype(np.int64) + di
                j = np.floor(uv[:, 1]).astype(np.int64) + dj
                ok = (i >= 0) & (i < k.width_px) & (j >= 0) & (j < k.height_px)
                ii, jj, zz, idk = i[ok], j[ok], z[ok] * 0.999, ids[ok]  # a curve wins over its own surface
                order = np.argsort(-zz)  # far first, so the nearest write lands last
                ii, jj, zz, idk = ii[order], jj[order], zz[order], idk[order]
                closer = zz < depth[jj, ii]
                depth[jj[closer], ii[closer]] = zz[closer]
                owner[jj[closer], ii[closer]] = idk[closer]

    def _segments(
        self, cam: FloatArray, k: CameraIntrinsics, depth: FloatArray, owner: NDArray[np.int64], offset: int
    ) -> None:
        a, b = cam[:, 0].copy(), cam[:, 1].copy()
        za, zb = a[:, 2], b[:, 2]
        keep = (za >= NEAR_M) | (zb >= NEAR_M)
        for p, q, zp, zq in ((a, b, za, zb), (b, a, zb, za)):
            cut = keep & (zp < NEAR_M)
            s = (NEAR_M - zp[cut]) / (zq[cut] - zp[cut])
            p[cut] = p[cut] + s[:, None] * (q[cut] - p[cut])
        idx = np.flatnonzero(keep)
        if len(idx) == 0:
            return
        ua, ub = k.project(a[idx]), k.project(b[idx])
        n = np.clip(np.ceil(np.linalg.norm(ub - ua, axis=1)) + 1, 2, 4000).astype(np.int64)
        rep = np.repeat(np.arange(len(idx)), n)
        start = np.cumsum(n) - n  # each segment's first sample: 0 .. 1 in n steps, as linspace does
        frac = (np.arange(len(rep)) - start[rep]) / (n[rep] - 1)
        pts = a[idx][rep] + frac[:, None] * (b[idx] - a[idx])[rep]
        self._splat(pts, offset + idx[rep], k, depth, owner, 0)

    def _points(
        self, cam: FloatArray, k: CameraIntrinsics, depth: FloatArray, owner: NDArray[np.int64], offset: int
    ) -> None:
        front = np.flatnonzero(cam[:, 2] >= NEAR_M)
        self._splat(cam[front], offset + front, k, depth, owner, 2)

    def _compose(
        self,
        k: CameraIntrinsics,
        pose: CameraPose,
        rot: FloatArray,
        origin: FloatArray,
        depth: FloatArray,
        owner: NDArray[np.int64],
    ) -> Frame:
        h, w = owner.shape
        rays = self._rays(k).reshape(-1, 3)
        lookup = owner.ravel() + 2  # 0 sky, 1 ground, 2... scene items
        # flat arrays and integer indices: numpy's boolean indexing of (H, W, 3) is several times slower
        colour = np.take(self._ctab, lookup, axis=0)
        temp = np.take(self._ttab, lookup)
        dots = np.take(self._dtab, lookup)
        sky = np.flatnonzero(lookup == 0)
        if sky.size:
            r = np.take(rays, sky, axis=0)
            # einsum, not @: numpy hands a flat (n, 3) @ (3,) to a multi-threaded BLAS, which on two busy
            # cores doubles the CPU for nothing
            up = np.einsum("nk,k->n", r, rot[:, 2])
            elev = np.clip(up / np.sqrt(np.einsum("nk,nk->n", r, r)), 0.0, 1.0)[:, None]
            colour[sky] = (1.0 - elev) * np.array([0.78, 0.85, 0.95]) + elev * np.array([0.35, 0.55, 0.90])
        ground = np.flatnonzero(lookup == 1)
        if ground.size:
            r, d = np.take(rays, ground, axis=0), np.take(depth.ravel(), ground)
            east = origin[0] + d * np.einsum("nk,k->n", r, rot[:, 0])
            north = origin[1] + d * np.einsum("nk,k->n", r, rot[:, 1])
            with np.errstate(invalid="ignore"):
                tile = (np.floor(east / _GROUND_TILE_M) + np.floor(north / _GROUND_TILE_M)) % 2
            light = (tile > 0).astype(np.intp)
            ground_colour = np.take(_GROUND_RGB, light, axis=0)
            # fade the far ground into the sky colour (aerial perspective), a cue for distance
            far = np.flatnonzero(d > 300.0)
            if far.size:
                fade = np.clip((d[far] - 300.0) / 1500.0, 0.0, 1.0)[:, None]
                ground_colour[far] = (1.0 - fade) * ground_colour[far] + fade * _HORIZON_RGB
            colour[ground] = ground_colour
            temp[ground] = _GROUND_C + 1.5 * light
        colour, temp, dots = colour.reshape(h, w, 3), temp.reshape(h, w), dots.reshape(h, w)
        return Frame(k, pose, depth, owner, dots, colour, temp)

    def _rays(self, k: CameraIntrinsics) -> FloatArray:
        rays = self._ray_cache.get(k)
        if rays is None:
            rays = self._ray_cache[k] = k.rays_cam()
        return rays


def horizontal_fov_deg(k: CameraIntrinsics) -> float:
    """The horizontal field of view of intrinsics ``k`` (deg)."""
    return math.degrees(2.0 * math.atan(k.width_px / (2.0 * k.fx_px)))
