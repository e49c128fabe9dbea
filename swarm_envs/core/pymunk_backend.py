"""Planar physics backend: B independent ``pymunk.Space`` worlds of N robots each.

Body state goes in and out through ``pymunk.batch`` (one call per world and substep, no per-body
Python). ``pymunk.batch`` also returns the static body that holds the walls, and its row order is
the space's native order, so rows are mapped to agents once per reset by BODY_ID. Sleeping stays
off (pymunk's default), so the row order cannot change during an episode.
"""

from __future__ import annotations

import math

import numpy as np
import pymunk
from pymunk.batch import BodyFields, Buffer, get_space_bodies, set_space_bodies

from swarm_envs.core.robots import AnkiVector, Blimp

# Robots get a collision category of their own (they still collide with everything), so a query
# can ask for static shapes only.
ROBOT_CATEGORY = 1 << 31
STATIC_ONLY = pymunk.ShapeFilter(mask=pymunk.ShapeFilter.ALL_MASKS() ^ ROBOT_CATEGORY)

# [angle, x, y, vx, vy, angular velocity]
_STATE_FIELDS = (
    BodyFields.ANGLE | BodyFields.POSITION | BodyFields.VELOCITY | BodyFields.ANGULAR_VELOCITY
)


def box_walls(bounds, thickness: float = 0.1):
    """Four wall segments whose inner faces lie exactly on ``bounds`` = (xmin, xmax, ymin, ymax).

    Returns a list of ((x0, y0), (x1, y1), radius) with the centre line pushed out by the radius.
    """
    xmin, xmax, ymin, ymax = bounds
    r = thickness / 2
    x0, x1, y0, y1 = xmin - r, xmax + r, ymin - r, ymax + r
    return [
        ((x0, y0), (x1, y0), r),
        ((x1, y0), (x1, y1), r),
        ((x1, y1), (x0, y1), r),
        ((x0, y1), (x0, y0), r),
    ]


def first_hit_query(space: pymunk.Space):
    """``query(start, end, shape_filter)`` -> fraction in [0, 1] of the first hit along the segment,
    or None when nothing is hit.

    Sensors cast hundreds of rays per step. pymunk's ``segment_query_first`` wraps every hit in Python
    objects that cost 3x the query itself, so when pymunk exposes its cffi handles this calls
    chipmunk's ``cpSpaceSegmentQueryFirst`` directly (same query, same result); otherwise it falls
    back to the public API.
    """
    try:
        from pymunk._chipmunk_cffi import ffi, lib

        handle = space._space
        info = ffi.new("cpSegmentQueryInfo *")
        null = ffi.NULL
        cast = lib.cpSpaceSegmentQueryFirst
    except (ImportError, AttributeError):  # pragma: no cover - other pymunk builds
        public = space.segment_query_first

        def query(start, end, shape_filter):
            hit = public(start, end, 0.0, shape_filter)
            return None if hit is None else hit.alpha

        return query

    def query(start, end, shape_filter):
        if cast(handle, start, end, 0.0, shape_filter, info) == null:
            return None
        return info.alpha

    return query


def static_shape(body: pymunk.Body, spec: tuple) -> pymunk.Shape:
    """A frictionless static shape from ``("segment", a, b, radius)``, ``("circle", centre,
    radius)`` or ``("polygon", vertices)``."""
    kind = spec[0]
    if kind == "segment":
        shape = pymunk.Segment(body, spec[1], spec[2], spec[3])
    elif kind == "circle":
        shape = pymunk.Circle(body, spec[2], offset=spec[1])
    elif kind == "polygon":
        shape = pymunk.Poly(body, spec[1])
    else:
        raise ValueError(f"static shape kind must be segment, circle or polygon, got {kind!r}")
    shape.friction, shape.elasticity = 0.0, 0.0
    return shape


class PymunkWorlds:
    """B pymunk worlds x N robots with state as (B, N, ...) numpy arrays.

    Args:
        n_worlds: B.
        n_agents: N.
        robot: a :class:`Blimp` (force-actuated circle) or :class:`AnkiVector` (velocity-actuated box).
        segments: static walls shared by every world, as ((x0, y0), (x1, y1), radius). Geometry that
            differs per world (a maze, a target) comes with each reset: ``reset(..., statics=...)``.
        control_dt: seconds per control step; physics substeps are chosen so that no point of a robot
            moves more than half its smallest half-size per substep (nothing tunnels through a wall),
            with at least two substeps (the authors' scenes ran at 0.05 s).
    """

    dims = 2

    def __init__(self, n_worlds: int, n_agents: int, robot, segments, control_dt: float):
        self.n_worlds, self.n_agents, self.robot = n_worlds, n_agents, robot
        self.segments = list(segments)
        self.control_dt = control_dt
        point_speed = robot.max_speed
        if isinstance(robot, AnkiVector):  # a spinning box's corners move faster than its centre
            point_speed += (
                2
                * robot.max_wheel_speed
                / robot.track
                * math.hypot(robot.length / 2, robot.width / 2)
            )
        self.substeps = max(2, math.ceil(point_speed * control_dt / (0.5 * robot.min_size)))
        self.physics_dt = control_dt / self.substeps
        # one record per agent in pymunk.batch's layout; the state arrays are views into it
        self._records = np.zeros((n_worlds, n_agents, 6))
        self.headings = self._records[..., 0]
        self.positions = self._records[..., 1:3]
        self.velocities = self._records[..., 3:5]
        self.angular_velocities = self._records[..., 5]
        self.spaces: list[pymunk.Space] = []

    # ------------------------------------------------------------------ build / reset
    def _build_space(self, positions: np.ndarray, headings: np.ndarray, statics=()):
        """One world; returns (space, batch row of every agent, number of batch records)."""
        space = pymunk.Space()
        space.gravity = (0.0, 0.0)
        for a, b, radius in self.segments:
            space.add(static_shape(space.static_body, ("segment", a, b, radius)))
        for spec in statics:  # static shapes hang on the static body: robot rows are unaffected
            space.add(static_shape(space.static_body, spec))
        robot = self.robot
        bodies = []
        for i in range(self.n_agents):
            if isinstance(robot, Blimp):
                body = pymunk.Body(
                    robot.mass, pymunk.moment_for_circle(robot.mass, 0, robot.radius)
                )
                shape = pymunk.Circle(body, robot.radius)
                shape.friction = 0.0  # smooth, light envelopes slide past each other
            else:
                size = (robot.length, robot.width)
                body = pymunk.Body(robot.mass, pymunk.moment_for_box(robot.mass, size))
                shape = pymunk.Poly.create_box(body, size)
                shape.friction = 0.5
            shape.elasticity = 0.0
            # the group lets a robot's own sensor ignore it; the category lets queries skip robots
            shape.filter = pymunk.ShapeFilter(group=i + 1, categories=ROBOT_CATEGORY)
            body.position = (float(positions[i, 0]), float(positions[i, 1]))
            body.angle = float(headings[i])
            space.add(body, shape)
            bodies.append(body)
        ids = Buffer()
        get_space_bodies(space, BodyFields.BODY_ID, ids)
        row_of = {bid: r for r, bid in enumerate(memoryview(ids.int_buf()).cast("P"))}
        rows = np.array([row_of[b.id] for b in bodies], dtype=np.intp)
        return space, rows, len(row_of)

    def reset(self, positions: np.ndarray, headings: np.ndarray, statics=None) -> None:
        """Rebuild every world (no contact cache survives, so a reset is fully deterministic).

        ``statics``: optional per-world lists of extra static shapes (see :func:`static_shape`).
        """
        if statics is None:
            statics = [()] * self.n_worlds
        if len(statics) != self.n_worlds:
            raise ValueError(f"statics must hold one shape list per world ({self.n_worlds})")
        built = [
            self._build_space(positions[w], headings[w], statics[w]) for w in range(self.n_worlds)
        ]
        self.spaces = [space for space, _, _ in built]
        self._rows = [rows for _, rows, _ in built]
        self.actuation = "force" if isinstance(self.robot, Blimp) else "velocity"
        width = 2 if self.actuation == "force" else 3
        if self.actuation == "velocity":
            r = self.robot
            self._inertia = pymunk.moment_for_box(r.mass, (r.length, r.width))
        counts = {records for _, _, records in built}
        self._same_layout = len(counts) == 1 and all(
            np.array_equal(rows, self._rows[0]) for rows in self._rows
        )
        if self._same_layout:
            # one (B, records, width) array, so a single numpy assignment feeds every world
            self._set_block = np.zeros((self.n_worlds, counts.pop(), width))
            self._set_arrays = list(self._set_block)
        else:
            self._set_arrays = [np.zeros((records, width)) for _, _, records in built]
        self._set_buffers = []
        for arr in self._set_arrays:
            buf = Buffer()
            buf.set_float_buf(arr.reshape(-1))
            self._set_buffers.append(buf)
        self._get_buffer = Buffer()
        for w in range(self.n_worlds):
            self._read(w)

    def _read(self, w: int) -> None:
        buf = self._get_buffer
        buf.clear()
        get_space_bodies(self.spaces[w], _STATE_FIELDS, buf)
        records = np.frombuffer(buf.float_buf(), dtype=np.float64).reshape(-1, 6)
        np.take(records, self._rows[w], axis=0, out=self._records[w])

    # ------------------------------------------------------------------ stepping
    def step(self, commands: np.ndarray) -> None:
        """Advance every world by one control period under (B, N, 2) commands."""
        robot = self.robot
        fields = (
            BodyFields.FORCE if self.actuation == "force" else BodyFields.FORCE | BodyFields.TORQUE
        )
        for _ in range(self.substeps):
            if self.actuation == "force":
                drive = robot.force(commands, self.velocities)
            else:
                # Wheel-driven bodies reach the commanded body velocity within one substep through a
                # force, not by overwriting the velocity: pymunk integrates forces before its contact
                # solver, so walls and other robots still stop them (an overwritten velocity would
                # discard the contact impulses and drive robots through walls).
                vel, omega = robot.body_velocity(commands, self.headings)
                rate = 1.0 / self.physics_dt
                force = robot.mass * rate * (vel - self.velocities)
                torque = self._inertia * rate * (omega - self.angular_velocities)
                drive = np.concatenate([force, torque[..., None]], axis=-1)
            if self._same_layout:
                self._set_block[:, self._rows[0]] = drive
            for w, space in enumerate(self.spaces):
                if not self._same_layout:
                    self._set_arrays[w][self._rows[w]] = drive[w]
                set_space_bodies(space, fields, self._set_buffers[w])
                space.step(self.physics_dt)
                self._read(w)

    # ------------------------------------------------------------------ queries
    def raycast(self, starts: np.ndarray, ends: np.ndarray) -> np.ndarray:
        """First hit along segments, as a fraction in [0, 1] of their length (1 = nothing hit).

        ``starts`` and ``ends`` are (B, N, R, 2): R rays per agent; a ray never sees its own robot.
        """
        b, n, r, _ = starts.shape
        out = np.ones((b, n, r))
        s_list, e_list = starts.tolist(), ends.tolist()
        filters = [pymunk.ShapeFilter(group=i + 1) for i in range(n)]
        for w, space in enumerate(self.spaces):
            query = first_hit_query(space)
            for i in range(n):
                for j in range(r):
                    alpha = query(s_list[w][i][j], e_list[w][i][j], filters[i])
                    if alpha is not None:
                        out[w, i, j] = alpha
        return out

    def line_of_sight(self, starts: np.ndarray, ends: np.ndarray, valid=None) -> np.ndarray:
        """(B, M) booleans: True when no static shape lies between the (B, M, 2) point pairs.

        One first-hit query per pair that sees static shapes only. ``valid``: optional (B, M) mask
        of the pairs to query (the others, e.g. padding of ragged batches, read True).
        """
        out = np.ones(starts.shape[:2], dtype=bool)
        s_list, e_list = starts.tolist(), ends.tolist()
        for w, space in enumerate(self.spaces):
            query = first_hit_query(space)
            todo = range(starts.shape[1]) if valid is None else np.flatnonzero(valid[w]).tolist()
            for q in todo:
                if query(s_list[w][q], e_list[w][q], STATIC_ONLY) is not None:
                    out[w, q] = False
        return out
