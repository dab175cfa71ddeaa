"""The 3D scene of a mission for the simulated sensors: its shapes as triangles, curves and points.

Each inspection shape and obstacle is projected and validated by the calculation's own geometry
(:func:`services.calculation.shapes.build_geometry`), then tessellated here: cylinder and cone walls as
``segments`` quads between their (possibly truncated) rims, end faces as fans, polygon and polyhedron
faces by ear clipping; lines, polylines and catenaries stay curves (drawn a pixel wide), points stay
points. Each solid carries an optical colour and a surface temperature (°C) for the thermal camera.
The ground is the plane ``up = 0`` of the take-off point, drawn by the renderer itself.
"""

from __future__ import annotations

import hashlib
from collections.abc import Sequence
from dataclasses import dataclass

import numpy as np
from numpy.typing import NDArray

from services.calculation.planner import mission_frame
from services.calculation.shapes import (
    CatenaryGeometry,
    CircleGeometry,
    ConicalGeometry,
    PointGeometry,
    PolygonGeometry,
    PolyhedronGeometry,
    PolylineGeometry,
    ShapeGeometry,
    ToEnu,
    build_geometry,
)
from shared.geodesy import LocalFrame
from shared.messages import mission as m

__all__ = ["Scene", "build_scene", "mission_to_enu", "triangulate_polygon"]

FloatArray = NDArray[np.float64]

_PALETTE = np.array(
    [[0.80, 0.45, 0.20], [0.55, 0.60, 0.70], [0.85, 0.80, 0.35], [0.45, 0.65, 0.45], [0.70, 0.40, 0.60]]
)
_OBSTACLE_COLOUR = np.array([0.45, 0.40, 0.38])


@dataclass(frozen=True)
class Scene:
    """Triangles ``(T, 3, 3)`` ENU m with colour ``(T, 3)`` in [0, 1] and temperature ``(T,)`` °C;
    curve segments ``(S, 2, 3)`` and points ``(P, 3)`` with their colours and temperatures."""

    triangles_enu_m: FloatArray
    triangle_colours: FloatArray
    triangle_temperatures_c: FloatArray
    triangle_owner: tuple[str, ...]
    segments_enu_m: FloatArray
    segment_colours: FloatArray
    segment_temperatures_c: FloatArray
    points_enu_m: FloatArray
    point_colours: FloatArray
    point_temperatures_c: FloatArray
    triangle_solid: NDArray[np.bool_] | None = None
    """True for faces of closed solids, wound outward (the renderer culls those facing away)."""

    @property
    def normals(self) -> FloatArray:
        """Unit normals ``(T, 3)`` of the triangles (sense from the vertex order)."""
        t = self.triangles_enu_m
        n = np.cross(t[:, 1] - t[:, 0], t[:, 2] - t[:, 0])
        length = np.linalg.norm(n, axis=1, keepdims=True)
        return n / np.where(length > 0, length, 1.0)


def mission_to_enu(frame: LocalFrame) -> ToEnu:
    """``to_enu(points)`` for geodetic mission points with heights above take-off (as the planner does)."""

    def to_enu(points: Sequence[m.GeoPoint]) -> FloatArray:
        rows = np.array(
            [
                [
                    q.latitude_deg,
                    q.longitude_deg,
                    frame.altitude_m + getattr(q, "height_above_takeoff_m", 0.0),
                ]
                for q in points
            ],
            dtype=float,
        )
        return frame.geodetic_to_enu(rows)

    return to_enu


def triangulate_polygon(vertices: FloatArray, normal: FloatArray) -> FloatArray:
    """Ear-clipping triangulation of a planar simple polygon ``(N, 3)``; triangles ``(N - 2, 3, 3)``
    wound counter-clockwise about ``normal``."""
    n = np.asarray(normal, float)
    a = np.cross(n, [1.0, 0.0, 0.0] if abs(n[0]) < 0.9 else [0.0, 1.0, 0.0])
    a /= np.linalg.norm(a)
    b = np.cross(n, a)
    flat = np.column_stack([vertices @ a, vertices @ b])
    idx = list(range(len(vertices)))
    area = 0.5 * float(np.sum(flat[:, 0] * np.roll(flat[:, 1], -1) - np.roll(flat[:, 0], -1) * flat[:, 1]))
    if area < 0:
        idx.reverse()
    out: list[tuple[int, int, int]] = []

    def cross2(o: FloatArray, p: FloatArray, q: FloatArray) -> float:
        return float((p[0] - o[0]) * (q[1] - o[1]) - (p[1] - o[1]) * (q[0] - o[0]))

    guard = 0
    while len(idx) > 3 and guard < 10 * len(vertices) ** 2:
        guard += 1
        for k in range(len(idx)):
            i0, i1, i2 = idx[k - 1], idx[k], idx[(k + 1) % len(idx)]
            p0, p1, p2 = flat[i0], flat[i1], flat[i2]
            if cross2(p0, p1, p2) <= 1e-12:
                continue  # reflex or degenerate corner
            inside = False
            for j in idx:
                if j in (i0, i1, i2):
                    continue
                q = flat[j]
                if cross2(p0, p1, q) >= 0 and cross2(p1, p2, q) >= 0 and cross2(p2, p0, q) >= 0:
                    inside = True
                    break
            if not inside:
                out.append((i0, i1, i2))
                idx.pop(k)
                break
        else:  # numerically stuck: fan the rest
            break
    out += [(idx[0], idx[k], idx[k + 1]) for k in range(1, len(idx) - 1)]
    return vertices[np.array(out)]


def _conical(g: ConicalGeometry, segments: int) -> tuple[FloatArray, FloatArray]:
    """Wall and end-face triangles, and the rim points (for nothing else)."""
    theta = np.linspace(0.0, 2.0 * np.pi, segments, endpoint=False)
    c = np.cos(theta)[:, None] * g.rotation[:, 0] + np.sin(theta)[:, None] * g.rotation[:, 1]
    b = g.base + g.rb * c
    d = g.axis_vector + (g.rt - g.rb) * c
    if g.planes is None:
        tb, tt = np.zeros(segments), np.ones(segments)
    else:
        (pb, nb), (pt, nt) = g.planes
        tb = ((pb - b) @ nb) / (d @ nb)
        tt = ((pt - b) @ nt) / (d @ nt)
    lo = b + tb[:, None] * d
    hi = b + tt[:, None] * d
    nxt = np.roll(np.arange(segments), -1)
    tris = [np.stack([lo, lo[nxt], hi[nxt]], axis=1), np.stack([lo, hi[nxt], hi], axis=1)]
    for rim in (lo, hi):
        if np.ptp(rim, axis=0).max() < 1e-9:
            continue  # an apex
        centre = rim.mean(axis=0)
        tris.append(np.stack([np.broadcast_to(centre, rim.shape), rim, rim[nxt]], axis=1))
    return np.concatenate(tris), hi


def _colour(key: str, obstacle: bool, k: int) -> FloatArray:
    if obstacle:
        return _OBSTACLE_COLOUR
    return _PALETTE[k % len(_PALETTE)]


def _temperature(key: str, obstacle: bool) -> float:
    """A deterministic surface temperature per shape (°C): inspected equipment runs warmer."""
    h = int(hashlib.sha256(key.encode()).hexdigest()[:8], 16) / 0xFFFFFFFF
    return (22.0 if obstacle else 30.0) + 10.0 * h


def build_scene(mission: m.MissionSpec, *, segments: int = 48, curve_step_m: float = 0.05) -> Scene:
    """Tessellate every inspection shape and obstacle of ``mission`` (ENU of :func:`mission_frame`).

    Parameters
    ----------
    segments : facets around a cylinder or cone.
    curve_step_m : spacing of the curve sub-segments of catenaries (m).

    Raises
    ------
    InputError
        A shape the calculation refuses (degenerate axis, non-planar polygon...), naming the field.
    """
    to_enu = mission_to_enu(mission_frame(mission))
    tris: list[FloatArray] = []
    tri_col: list[FloatArray] = []
    tri_temp: list[FloatArray] = []
    owner: list[str] = []
    segs: list[FloatArray] = []
    seg_col: list[FloatArray] = []
    seg_temp: list[FloatArray] = []
    pts: list[FloatArray] = []
    pt_col: list[FloatArray] = []
    pt_temp: list[FloatArray] = []
    solid: list[NDArray[np.bool_]] = []
    items: list[tuple[str, m.Shape, bool, str]] = [
        (i.id, i.shape, False, f"inspections[{k}].shape") for k, i in enumerate(mission.inspections)
    ] + [(o.id, o.shape, True, f"obstacles[{k}].shape") for k, o in enumerate(mission.obstacles)]
    for k, (sid, shape, obstacle, field) in enumerate(items):
        g: ShapeGeometry = build_geometry(shape, to_enu, field)
        colour, temp = _colour(sid, obstacle, k), _temperature(sid, obstacle)
        t: FloatArray | None = None
        closed = False
        if isinstance(g, ConicalGeometry):
            t, _ = _conical(g, segments)
            closed = True
        elif isinstance(g, PolyhedronGeometry):
            t = np.concatenate([triangulate_polygon(f.vertices, f.normal) for f in g.faces.values()])
            closed = g.convex
        elif isinstance(g, PolygonGeometry):
            t = triangulate_polygon(g.vertices, g.normal)
        elif isinstance(g, CircleGeometry):
            theta = np.linspace(0.0, 2.0 * np.pi, segments, endpoint=False)
            rim = g.center + g.radius_m * (
                np.cos(theta)[:, None] * g.rotation[:, 0] + np.sin(theta)[:, None] * g.rotation[:, 1]
            )
            t = np.stack([np.broadcast_to(g.center, rim.shape), rim, np.roll(rim, -1, axis=0)], axis=1)
        elif isinstance(g, CatenaryGeometry):
            n = max(2, int(np.ceil(g.span_m / curve_step_m)) + 1)
            chain = g.point_at(np.linspace(0.0, g.span_m, min(n, 2000)))
            s = np.stack([chain[:-1], chain[1:]], axis=1)
        elif isinstance(g, PolylineGeometry):
            s = np.stack([g.vertices[:-1], g.vertices[1:]], axis=1)
        elif isinstance(g, PointGeometry):
            pts.append(g.point[None, :])
            pt_col.append(colour[None, :])
            pt_temp.append(np.array([temp]))
            continue
        if t is not None:
            if closed:  # wind every face outward: away from the solid's centroid (convex solids)
                centre = t.reshape(-1, 3).mean(axis=0)
                normals = np.cross(t[:, 1] - t[:, 0], t[:, 2] - t[:, 0])
                inward = np.einsum("tk,tk->t", normals, t.mean(axis=1) - centre) < 0.0
                t = t.copy()
                t[inward] = t[inward][:, ::-1]
            solid.append(np.full(len(t), closed))
            tris.append(t)
            tri_col.append(np.broadcast_to(colour, (len(t), 3)))
            tri_temp.append(np.full(len(t), temp))
            owner += [sid] * len(t)
        else:
            segs.append(s)
            seg_col.append(np.broadcast_to(colour, (len(s), 3)))
            seg_temp.append(np.full(len(s), temp))

    def cat(parts: list[FloatArray], shape: tuple[int, ...]) -> FloatArray:
        return np.concatenate(parts).astype(float) if parts else np.zeros((0, *shape))

    return Scene(
        triangles_enu_m=cat(tris, (3, 3)),
        triangle_colours=cat(tri_col, (3,)),
        triangle_temperatures_c=cat(tri_temp, ()),
        triangle_owner=tuple(owner),
        segments_enu_m=cat(segs, (2, 3)),
        segment_colours=cat(seg_col, (3,)),
        segment_temperatures_c=cat(seg_temp, ()),
        points_enu_m=cat(pts, (3,)),
        point_colours=cat(pt_col, (3,)),
        point_temperatures_c=cat(pt_temp, ()),
        triangle_solid=np.concatenate(solid) if solid else np.zeros(0, dtype=bool),
    )
