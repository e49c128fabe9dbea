"""First-hit rays against box robots and static segments, for all (world, robot, ray) at once.

This is chipmunk's ``cpSpaceSegmentQueryFirst`` (radius 0) redone in numpy for the shapes that
:class:`~swarm_envs.core.pymunk_backend.PymunkWorlds` builds for box robots: every robot is a
``Poly.create_box`` (no bevel radius) on a body whose centre of gravity is its position, and the
walls are ``Segment`` shapes (with a radius) on the static body. A ray never sees its own robot.

The arithmetic follows chipmunk's source operation by operation (Munk2D, the chipmunk fork that
pymunk 7 ships: ``cpPolyShapeCacheData``, ``cpShapeSegmentQuery``, ``cpPolyShapePointQuery``,
``cpPolyShapeSegmentQuery``, ``cpSegmentShapePointQuery``, ``cpSegmentShapeSegmentQuery`` and
``CircleSegmentQuery``), in the same order and in float64 (pymunk builds chipmunk with
``-std=c99``: no fused multiply-adds, no fast-math), so that the fractions are chipmunk's to the
bit, including these details of chipmunk's:

- a ray that starts inside (or on) a shape hits it at 0 (chipmunk point-queries the start first);
- a box face with ``|a.n - b.n| < 1e-5`` (the ray nearly parallel to it) is skipped ("divisor is
  near zero");
- when two faces of one box accept the ray (through a corner), the later face gives the fraction;
- a wall's rounded end caps (its radius) are queried only when the ray's line passes beside the
  offset segment.

Chipmunk prunes shapes with its bounding-box tree, so it could in principle skip a shape whose
fraction lies within rounding of a closer shape's (the answers would then differ in the last
bits); here the pruning is geometric and conservative (a shape is skipped only when it lies
more than 1e-9 m from the ray), so it never changes a result. ``tests/test_raycast.py`` compares
the two on random and contrived configurations.
"""

from __future__ import annotations

import math

import numpy as np

DBL_MIN = 2.2250738585072014e-308  # CPFLOAT_MIN, added in cpvnormalize
NEAR_ZERO_DIVISOR = 10e-6  # cpPolyShapeSegmentQuery skips faces with |a.n - b.n| below this
CULL_MARGIN = 1e-9  # metres: shapes farther than this from a ray are not tested
_ON_EDGE = 1e-12  # |n . (p - v)| below this: the start may lie on the edge; check it exactly
_PREVIOUS = [3, 0, 1, 2]  # vertex i - 1 (face i runs from it to vertex i)


def _normalize(x: float, y: float) -> tuple[float, float]:
    """``cpvnormalize``: v * (1 / (|v| + DBL_MIN))."""
    k = 1.0 / (math.sqrt(x * x + y * y) + DBL_MIN)
    return x * k, y * k


def box_planes(length: float, width: float) -> tuple[np.ndarray, np.ndarray]:
    """Body-frame vertices and face normals, (4, 2) each, as ``cpBoxShapeNew(length, width, 0)``
    stores them: vertex i ends face i, whose outward normal is ``normalize(rperp(v_i - v_i-1))``."""
    hw, hh = length / 2.0, width / 2.0
    verts = [(hw, -hh), (hw, hh), (-hw, hh), (-hw, -hh)]
    normals = []
    for i in range(4):
        (ax, ay), (bx, by) = verts[i - 1], verts[i]
        dx, dy = bx - ax, by - ay
        normals.append(_normalize(dy, -dx))  # cpvrperp(b - a) = (y, -x)
    return np.array(verts), np.array(normals)


class Walls:
    """Static segments ((x0, y0), (x1, y1), radius) as chipmunk caches them on the static body.

    The static body's transform is chipmunk's SetTransform at angle 0 (a = d = 1, b = 0, c = -0.0,
    tx = ty = 0); endpoints and normal go through it as ``cpTransformPoint`` / ``cpTransformVect``
    do (identities up to the sign of a zero, kept anyway).
    """

    def __init__(self, segments):
        ta, tb, tn, radius = [], [], [], []
        a, b, c, d = 1.0, 0.0, -0.0, 1.0
        for (x0, y0), (x1, y1), r in segments:
            x0, y0, x1, y1 = float(x0), float(y0), float(x1), float(y1)
            ux, uy = _normalize(x1 - x0, y1 - y0)
            nx, ny = uy, -ux  # cpvrperp(cpvnormalize(b - a))
            ta.append((a * x0 + c * y0 + 0.0, b * x0 + d * y0 + 0.0))
            tb.append((a * x1 + c * y1 + 0.0, b * x1 + d * y1 + 0.0))
            tn.append((a * nx + c * ny, b * nx + d * ny))
            radius.append(float(r))
        self.ta = np.array(ta, dtype=np.float64).reshape(-1, 2)
        self.tb = np.array(tb, dtype=np.float64).reshape(-1, 2)
        self.tn = np.array(tn, dtype=np.float64).reshape(-1, 2)
        self.radius = np.array(radius, dtype=np.float64)
        # bounding boxes (chipmunk's cpSegmentShapeCacheData), widened by the cull margin
        self.lo = np.minimum(self.ta, self.tb) - self.radius[:, None] - CULL_MARGIN
        self.hi = np.maximum(self.ta, self.tb) + self.radius[:, None] + CULL_MARGIN

    def __len__(self) -> int:
        return len(self.radius)


def _circle_query(ax, ay, bx, by, cx, cy, r1):
    """``CircleSegmentQuery`` with r2 = 0: (hit, t) of the segment a -> b on a circle."""
    dax, day = ax - cx, ay - cy
    dbx, dby = bx - cx, by - cy
    rsum = r1 + 0.0
    aa = dax * dax + day * day
    ab = dax * dbx + day * dby
    bb = dbx * dbx + dby * dby
    qa = aa - 2.0 * ab + bb
    qb = ab - aa
    det = qb * qb - qa * (aa - rsum * rsum)
    ok = det >= 0.0
    with np.errstate(invalid="ignore", divide="ignore"):
        t = (-qb - np.sqrt(np.where(ok, det, 0.0))) / qa
    ok &= (t >= 0.0) & (t <= 1.0)
    return ok, t


def _closest_distance(px, py, v0x, v0y, v1x, v1y):
    """``cpvdist(p, cpClosetPointOnSegment(p, v0, v1))``."""
    dx, dy = v0x - v1x, v0y - v1y
    with np.errstate(invalid="ignore", divide="ignore"):
        t = ((px - v1x) * dx + (py - v1y) * dy) / (dx * dx + dy * dy)
    t = np.where(t < 1.0, t, 1.0)  # cpfclamp01 = cpfmax(0, cpfmin(t, 1)), NaN -> 1 as in C
    t = np.where(0.0 > t, 0.0, t)
    ex, ey = px - (v1x + dx * t), py - (v1y + dy * t)
    return np.sqrt(ex * ex + ey * ey)


def _wall_fractions(walls: Walls, w, ax, ay, bx, by):
    """(hit, t) of rays on walls, one (ray, wall) pair per entry of the flat arrays (``w`` the
    wall of each), as chipmunk's cpShapeSegmentQuery on a Segment."""
    tax, tay = walls.ta[w, 0], walls.ta[w, 1]
    tbx, tby = walls.tb[w, 0], walls.tb[w, 1]
    nx, ny = walls.tn[w, 0], walls.tn[w, 1]
    seg_r = walls.radius[w]
    # cpSegmentShapeSegmentQuery (r2 = 0)
    d = (tax - ax) * nx + (tay - ay) * ny
    r = seg_r + 0.0
    positive = d > 0.0
    fnx, fny = np.where(positive, -nx, nx), np.where(positive, -ny, ny)
    offx, offy = fnx * r - ax, fny * r - ay
    sax, say = tax + offx, tay + offy
    sbx, sby = tbx + offx, tby + offy
    dx, dy = bx - ax, by - ay
    straight = (dx * say - dy * sax) * (dx * sby - dy * sbx) <= 0.0
    d_offset = d + np.where(positive, -r, r)
    ad = -d_offset
    bd = (dx * nx + dy * ny) - d_offset
    hit = straight & (ad * bd < 0.0)
    with np.errstate(invalid="ignore", divide="ignore"):
        t = ad / (ad - bd)
    caps = np.flatnonzero(~straight & (r != 0.0))  # the rounded ends, when the line passes beside
    if len(caps):
        cax, cay, cbx, cby = ax[caps], ay[caps], bx[caps], by[caps]
        hit1, t1 = _circle_query(cax, cay, cbx, cby, tax[caps], tay[caps], seg_r[caps])
        hit2, t2 = _circle_query(cax, cay, cbx, cby, tbx[caps], tby[caps], seg_r[caps])
        first = np.where(hit1, t1, 1.0) < np.where(hit2, t2, 1.0)
        hit[caps] = np.where(first, hit1, hit2)
        t[caps] = np.where(first, t1, t2)
    # cpShapeSegmentQuery point-queries the start first: inside the rounded segment (distance
    # <= 0) is a hit at 0. Only starts within the radius of the wall's line can be inside.
    maybe = np.flatnonzero(np.abs(d) <= r + CULL_MARGIN)
    if len(maybe):
        dist = _closest_distance(
            ax[maybe], ay[maybe], tax[maybe], tay[maybe], tbx[maybe], tby[maybe]
        )
        inside = maybe[dist - seg_r[maybe] <= 0.0]
        hit[inside] = True
        t[inside] = 0.0
    return hit, t


def _box_fractions(ax, ay, bx, by, vx, vy, nx, ny):
    """(hit, t) of rays on boxes, as chipmunk's cpShapeSegmentQuery on a Poly of radius 0.

    Rays are (Q,) arrays; the boxes' world vertices and normals are (4, Q), face by face (face i
    runs from vertex i - 1 to vertex i). Call under ``np.errstate(all="ignore")``: faces that
    chipmunk skips may divide by zero here.
    """
    # cpPolyShapePointQuery: the start is inside (or on) the box unless a face sees it outside
    side = nx * (ax - vx) + ny * (ay - vy)
    out = side > 0.0
    outside = out[0] | out[1] | out[2] | out[3]
    inside = ~outside
    small = np.abs(side) < _ON_EDGE
    near = outside & (small[0] | small[1] | small[2] | small[3])
    if near.any():  # outside but maybe exactly on an edge (distance 0): chipmunk's exact test
        q = np.flatnonzero(near)
        v0x, v0y, v1x, v1y = vx[_PREVIOUS][:, q], vy[_PREVIOUS][:, q], vx[:, q], vy[:, q]
        dist = _closest_distance(ax[q], ay[q], v0x, v0y, v1x, v1y).min(axis=0)
        inside[q] |= dist <= 0.0
    # cpPolyShapeSegmentQuery (rsum = 0)
    an = ax * nx + ay * ny
    d = an - (vx * nx + vy * ny)
    den = an - (bx * nx + by * ny)
    ok = d >= 0.0
    ok &= np.abs(den) >= NEAR_ZERO_DIVISOR  # chipmunk skips -1e-5 < den < 1e-5
    t = d / den
    ok &= t >= 0.0
    ok &= t <= 1.0
    one_minus = 1.0 - t
    px = ax * one_minus + bx * t
    py = ay * one_minus + by * t
    dt = nx * py - ny * px
    ok &= nx * vy[_PREVIOUS] - ny * vx[_PREVIOUS] <= dt  # dtMin <= dt
    ok &= dt <= nx * vy - ny * vx  # dt <= dtMax
    alpha = np.where(ok[0], t[0], 1.0)
    for i in (1, 2, 3):  # the last accepting face wins, as in chipmunk's loop
        alpha = np.where(ok[i], t[i], alpha)
    hit = inside | ok[0] | ok[1] | ok[2] | ok[3]
    alpha[inside] = 0.0
    return hit, alpha


class BoxRayCaster:
    """First-hit fractions of (B, N, R) rays among N box robots per world and shared walls.

    Args:
        length, width: the robots' box (``Poly.create_box((length, width))``, radius 0).
        segments: static walls ((x0, y0), (x1, y1), radius) shared by every world.
    """

    def __init__(self, length: float, width: float, segments=()):
        self.verts, self.normals = box_planes(length, width)
        self.walls = Walls(segments)
        hw, hh = length / 2.0, width / 2.0
        self.reach = math.hypot(hw, hh) + CULL_MARGIN  # no point of a box lies farther out

    def box_geometry(self, centres: np.ndarray, headings: np.ndarray):
        """World vertices and normals, (B, N, 4) each of x and y, as ``cpPolyShapeCacheData``
        computes them from the body transform (rot = (cos a, sin a), cog at the position)."""
        cos, sin = np.cos(headings)[..., None], np.sin(headings)[..., None]
        neg_sin = -sin  # the transform's c entry
        lx, ly = self.verts[:, 0], self.verts[:, 1]
        mx, my = self.normals[:, 0], self.normals[:, 1]
        px, py = centres[..., 0:1], centres[..., 1:2]
        vx = cos * lx + neg_sin * ly + px
        vy = sin * lx + cos * ly + py
        nx = cos * mx + neg_sin * my
        ny = sin * mx + cos * my
        return vx, vy, nx, ny

    def cast(self, starts, ends, centres, headings) -> np.ndarray:
        """(B, N, R) fractions in [0, 1] of the first hit along ``starts`` -> ``ends`` (B, N, R, 2)
        (1 = nothing hit); ray (w, i, r) ignores robot i of world w. ``centres`` (B, N, 2) and
        ``headings`` (B, N) must be the bodies' positions and angles (what chipmunk holds)."""
        starts, ends = np.asarray(starts, np.float64), np.asarray(ends, np.float64)
        b, n, r, _ = starts.shape
        out = np.ones(b * n * r)
        ax, ay = starts[..., 0].ravel(), starts[..., 1].ravel()
        bx, by = ends[..., 0].ravel(), ends[..., 1].ravel()
        walls = self.walls
        if len(walls):  # (ray, wall) pairs whose bounding boxes meet
            lo_x, hi_x = np.minimum(ax, bx), np.maximum(ax, bx)
            lo_y, hi_y = np.minimum(ay, by), np.maximum(ay, by)
            near = hi_x[:, None] >= walls.lo[:, 0]
            near &= lo_x[:, None] <= walls.hi[:, 0]
            near &= hi_y[:, None] >= walls.lo[:, 1]
            near &= lo_y[:, None] <= walls.hi[:, 1]
            q, w = np.nonzero(near)
            if len(q):
                hit, t = _wall_fractions(walls, w, ax[q], ay[q], bx[q], by[q])
                np.minimum.at(out, q[hit], t[hit])
        if n > 1:
            self._cast_boxes(out, (b, n, r), ax, ay, bx, by, centres, headings)
        return out.reshape(b, n, r)

    def _cast_boxes(self, out, shape, ax, ay, bx, by, centres, headings):
        b, n, r = shape
        cx, cy = centres[..., 0], centres[..., 1]  # (B, N)
        # Candidate (world, robot, other robot) pairs: the other's box meets a circle that holds
        # all of the robot's rays (centred on their mean midpoint; convexity bounds its radius
        # by the farthest ray end).
        rax, ray_ = ax.reshape(b * n, r), ay.reshape(b * n, r)
        rbx, rby = bx.reshape(b * n, r), by.reshape(b * n, r)
        mx = (rax + rbx).mean(axis=1, keepdims=True) * 0.5
        my = (ray_ + rby).mean(axis=1, keepdims=True) * 0.5
        ex, ey = rbx - mx, rby - my
        sx, sy = rax - mx, ray_ - my
        radius = np.sqrt(np.maximum(ex * ex + ey * ey, sx * sx + sy * sy).max(axis=1))
        radius += self.reach + CULL_MARGIN  # the last for the rounding of mx, my and radius
        radius *= radius
        if n < _TREE_MIN_ROBOTS:
            gx = mx.reshape(b, n, 1) - cx[:, None, :]  # (B, N, N)
            gy = my.reshape(b, n, 1) - cy[:, None, :]
            gx *= gx
            gy *= gy
            gx += gy
            pair = gx <= radius.reshape(b, n, 1)
            pair &= ~np.eye(n, dtype=bool)  # a ray never sees its own robot
            pw, pi, pk = np.nonzero(pair)
        else:
            pw, pi, pk = _pairs_within(mx.reshape(b, n), my.reshape(b, n), cx, cy, radius)
        if len(pw) == 0:
            return
        # the rays of those pairs that pass within reach of the other robot's centre
        rows, others = pw * n + pi, pw * n + pk
        pax, pay = rax[rows], ray_[rows]  # (P, R)
        dx, dy = rbx[rows] - pax, rby[rows] - pay
        wx = cx.reshape(-1, 1)[others] - pax
        wy = cy.reshape(-1, 1)[others] - pay
        length2 = dx * dx
        length2 += dy * dy
        np.maximum(length2, DBL_MIN, out=length2)  # a ray of length 0: s = 0
        s = wx * dx
        s += wy * dy
        s /= length2
        np.clip(s, 0.0, 1.0, out=s)
        dx *= s
        dy *= s
        wx -= dx
        wy -= dy
        wx *= wx
        wy *= wy
        wx += wy
        p, j = np.nonzero(wx <= self.reach * self.reach)
        if len(p) == 0:
            return
        ray, other = rows[p] * r + j, others[p]
        vx, vy, nx, ny = (
            g.reshape(-1, 4).T[:, other] for g in self.box_geometry(centres, headings)
        )
        with np.errstate(all="ignore"):
            hit, t = _box_fractions(ax[ray], ay[ray], bx[ray], by[ray], vx, vy, nx, ny)
        np.minimum.at(out, ray[hit], t[hit])


# From this many robots on, candidate pairs come from a KD-tree, not an (N, N) array per world.
_TREE_MIN_ROBOTS = 128


def _pairs_within(mx, my, cx, cy, radius2):
    """(world, robot, other) with other != robot and |m_robot - c_other|^2 <= radius2[robot]: a
    superset (the radii grown by 1e-9) of the dense test's pairs, which the exact tests then
    filter, so the readings do not change. mx, my, cx, cy: (B, N); radius2: (B * N, 1)."""
    from scipy.spatial import cKDTree

    b, n = cx.shape
    radius = np.sqrt(radius2.reshape(b, n)) * (1 + 1e-9)
    worlds, robots, others = [], [], []
    for w in range(b):
        tree = cKDTree(np.stack([cx[w], cy[w]], axis=1))
        found = tree.query_ball_point(np.stack([mx[w], my[w]], axis=1), radius[w])
        sizes = np.fromiter(map(len, found), dtype=np.intp, count=n)
        robot = np.repeat(np.arange(n), sizes)
        other = np.fromiter(
            (j for row in found for j in row), dtype=np.intp, count=int(sizes.sum())
        )
        keep = robot != other
        robots.append(robot[keep])
        others.append(other[keep])
        worlds.append(np.full(int(keep.sum()), w, dtype=np.intp))
    pw, pi, pk = np.concatenate(worlds), np.concatenate(robots), np.concatenate(others)
    order = np.lexsort((pk, pi, pw))  # np.nonzero's order, so that ties resolve alike
    return pw[order], pi[order], pk[order]
