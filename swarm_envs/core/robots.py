"""Robot models: how a command becomes forces or body velocities, and what a robot is.

Robots are engine-agnostic. A physics backend asks the robot, at every physics substep, what to apply
to its bodies given the current velocities (and headings), all as (B, N, ...) numpy arrays. Whatever
differs between robots lives here, so that backends, tasks and the renderer never ask which robot
they hold:

- ``actuation``: ``"force"`` (``force(command, velocity)``) or ``"velocity"``
  (``body_velocity(command, heading)``, which the backend tracks);
- ``footprint``: the planar body, ``("circle", radius)`` or ``("box", length, width)``, and
  ``friction``, its surface friction in the planar backend;
- ``half_length`` (half the longest extent), ``min_size`` (half the smallest) and
  ``max_point_speed`` (the fastest any point of the body moves);
- sensing: ``flies`` (holds an altitude, so distances to others are 3-D), ``ktant_frame``
  (``"global"`` or ``"local"``: k-tant bearings from the world's x axis or from the heading) and
  ``has_proximity`` (a forward proximity sensor);
- ``spawn_pose(rng, n)``: the start altitude and heading; ``draw(canvas, xy, heading, colour)``.

Figures from the authors' code (see ``shared/reference/original-implementation.md``).
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from functools import cached_property

import numpy as np

OUTLINE = (0, 0, 0)  # rendered outline and heading marker


@dataclass(frozen=True)
class Blimp:
    """GT-MAB blimp: a neutrally buoyant sphere with holonomic horizontal thrust.

    Horizontal control is a P velocity controller with gain 1 (F = m (v_cmd - v)) whose force is
    clamped per axis at two motors' worth (2 x 0.02942 N). Quadratic drag -c|v|v is calibrated so that
    the clamped thrust balances drag at the terminal speed of 1.75 m/s: c = F_max / 1.75^2.
    """

    name: str = "blimp"
    radius: float = 0.32
    mass: float = 0.107
    motor_force: float = 0.02942
    terminal_speed: float = 1.75
    max_command: float = 1.0  # (vx, vy) in [-1, 1] m/s, world frame
    altitude_band: tuple[float, float] = (0.8, 1.2)
    actuation: str = "force"

    # model constants (class attributes, not fields)
    friction = 0.0  # frictionless envelopes slide past each other and the walls
    flies = True  # holds an altitude in ``altitude_band``: neighbour distances are 3-D
    ktant_frame = "global"  # a blimp never rotates, so its sectors are the world's
    has_proximity = False

    # cached: force() reads them at every substep (cached_property works on frozen dataclasses)
    @cached_property
    def max_force(self) -> float:
        return 2.0 * self.motor_force

    @cached_property
    def drag_coefficient(self) -> float:
        return self.max_force / self.terminal_speed**2

    @property
    def max_speed(self) -> float:
        return self.terminal_speed

    @property
    def min_size(self) -> float:
        return self.radius

    @property
    def half_length(self) -> float:
        return self.radius

    @property
    def max_point_speed(self) -> float:
        return self.terminal_speed  # it translates only

    @property
    def footprint(self) -> tuple:
        return ("circle", self.radius)

    def spawn_pose(self, rng: np.random.Generator, n: int) -> tuple[np.ndarray, np.ndarray]:
        """(n,) start altitudes ~ U(altitude_band) (drawn from ``rng``) and (n,) zero headings."""
        return rng.uniform(*self.altitude_band, size=n), np.zeros(n)

    def draw(self, canvas, xy, heading, colour) -> None:
        """A disc with an outline (a blimp has no visible heading); a dot without one when the disc
        is under 3 px across (large swarms), where the outline would hide the colour."""
        canvas.circle(xy, self.radius, colour)
        if self.radius * canvas.scale >= 1.5:
            canvas.circle(xy, self.radius, OUTLINE, 1)

    def force(self, command: np.ndarray, velocity: np.ndarray) -> np.ndarray:
        """(B, N, 2) command and velocity -> (B, N, 2) horizontal force (N)."""
        limit = self.max_force
        thrust = command - velocity  # in place from here: this runs at every substep
        thrust *= self.mass
        np.maximum(thrust, -limit, out=thrust)
        np.minimum(thrust, limit, out=thrust)
        drag = np.hypot(velocity[..., 0], velocity[..., 1])
        drag *= self.drag_coefficient  # c |v|, then times v
        thrust -= drag[..., None] * velocity
        return thrust


@dataclass(frozen=True)
class AnkiVector:
    """Anki Vector: a small differential-drive robot.

    The command is (left, right) wheel speed in m/s, clipped to [-0.22, 0.22]. The body velocity follows
    the unicycle model v = (l + r) / 2 along the heading, w = (r - l) / track.
    """

    name: str = "anki"
    length: float = 0.08
    width: float = 0.058
    mass: float = 0.18
    track: float = 0.047
    max_wheel_speed: float = 0.22
    proximity_range: float = 0.3
    proximity_min: float = 0.03
    proximity_cone: float = np.deg2rad(25.0)  # full angle
    proximity_offset: float = 0.04  # mounted this far ahead of the centre
    actuation: str = "velocity"

    # model constants (class attributes, not fields)
    friction = 0.5
    flies = False  # on the table: neighbour distances are planar
    ktant_frame = "local"  # sectors relative to the heading
    has_proximity = True  # readings in [proximity_min, proximity_range]

    @property
    def max_command(self) -> float:
        return self.max_wheel_speed

    @property
    def max_speed(self) -> float:
        return self.max_wheel_speed

    @property
    def min_size(self) -> float:
        return 0.5 * self.width

    @property
    def half_length(self) -> float:
        return self.length / 2

    @property
    def max_point_speed(self) -> float:
        """The centre's top speed plus the spin of the box's corners at full opposite wheels."""
        spin = 2 * self.max_wheel_speed / self.track * math.hypot(self.length / 2, self.width / 2)
        return self.max_speed + spin

    @property
    def footprint(self) -> tuple:
        return ("box", self.length, self.width)

    def spawn_pose(self, rng: np.random.Generator, n: int) -> tuple[np.ndarray, np.ndarray]:
        """(n,) zero altitudes and (n,) headings ~ U[0, 2 pi) (drawn from ``rng``)."""
        return np.zeros(n), rng.uniform(0.0, 2 * np.pi, size=n)

    def draw(self, canvas, xy, heading, colour) -> None:
        """The body's rectangle and a heading marker."""
        c, s = np.cos(heading), np.sin(heading)
        hl, hw = self.length / 2, self.width / 2
        corners = [(hl, hw), (-hl, hw), (-hl, -hw), (hl, -hw)]
        canvas.polygon([(xy[0] + c * x - s * y, xy[1] + s * x + c * y) for x, y in corners], colour)
        canvas.line(xy, (xy[0] + c * hl * 1.6, xy[1] + s * hl * 1.6), OUTLINE, 2)

    def body_velocity(self, command: np.ndarray, heading: np.ndarray):
        """(B, N, 2) wheel speeds and (B, N) heading -> ((B, N, 2) velocity, (B, N) angular velocity)."""
        left, right = command[..., 0], command[..., 1]
        forward = 0.5 * (left + right)
        velocity = np.stack([forward * np.cos(heading), forward * np.sin(heading)], axis=-1)
        return velocity, (right - left) / self.track


ROBOTS = {"blimp": Blimp(), "anki": AnkiVector()}
