"""Pedestrians: people walking through the world, seen by the LRF (the camera does not see them).

Each person walks a random piecewise-linear path at `people_speed_m_s` between random waypoints
of the world's free floor and stands still for U(0, PAUSE_MAX_S) at each. A waypoint is drawn
uniformly in the walls' bounding box and rejected when it lies within WAYPOINT_CLEAR_M of a wall,
when the straight path to it from the previous one crosses a wall or passes within
radius + PATH_MARGIN_M of one, or when that leg is shorter than MIN_LEG_M. The first waypoint (where
the person stands at the start) is drawn the same way from the robot's start position, at least
START_AWAY_M from it: so a person is always in the robot's part of the world, never behind a wall.

Near the robot (the robot does not avoid anyone; people avoid the robot): a person never takes a
step that ends within `keep_off_m` of the robot's true position. They go round it instead (a step
at 45, else 90 degrees to their way, on the side they last chose first), and wait where there is
no room for that. When the robot itself comes within `keep_off_m` (it drives at them), they step
out of its way at walking speed: straight away from it, else at 45 or 90 degrees to that; if a
wall is in the way of all of these, they stand. Every such step keeps them radius +
PATH_MARGIN_M off every wall. Afterwards they walk on to their waypoint, or draw a new one if the
straight path to it is no longer clear. Someone who has been near the robot (within keep_off_m +
NEAR_EXTRA_M) for REPLAN_AFTER_S heads for a new waypoint on a leg that leaves the robot, rather
than walk alongside it.

Positions are computed on a PEOPLE_DT_US (10 ms) grid and are linear in between (positions_at).
Each person has a random stream of their own (a child of the run's "people" stream), and people
do not interact with each other: person i walks the same path whatever the number of people.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field

import numpy as np
import numpy.typing as npt

F64 = npt.NDArray[np.float64]
I64 = npt.NDArray[np.int64]

PEOPLE_DT_US = 10_000  # position grid
WAYPOINT_CLEAR_M = 0.4  # a waypoint's distance from every wall, at least
PATH_MARGIN_M = 0.1  # a person's centre stays radius + this off every wall along a leg
MIN_LEG_M = 1.0  # shortest leg between two waypoints
START_AWAY_M = 1.5  # a person starts at least this far from the robot's start
PAUSE_MAX_S = 2.0  # standing time at each waypoint, uniform in [0, this]
REPLAN_AFTER_S = 1.0  # this long near the robot (within keep_off + NEAR_EXTRA_M): someone
NEAR_EXTRA_M = 0.3  #    heads for a new waypoint instead, on a leg away from the robot
REPLAN_COS = 0.5  # ... whose leg heads away from the robot: within 60 deg of straight away
MAX_TRIES = 4000  # waypoint draws before giving up


@dataclass
class People:
    """Where every person is, on the grid t_us (positions linear in between)."""

    t_us: I64  # (T,) grid times, PEOPLE_DT_US apart
    xy_m: F64  # (P, T, 2) centre positions, world frame
    radius_m: float
    waypoints: list[F64] = field(default_factory=list)  # per person (K, 2), in the order walked
    evade_steps: int = 0  # grid steps in which someone stepped out of the robot's way
    detour_steps: int = 0  # grid steps in which someone walked round the robot
    wait_steps: int = 0  # grid steps in which someone waited for the robot to pass
    replans: int = 0  # new waypoints drawn because the robot held someone up

    @property
    def count(self) -> int:
        return int(self.xy_m.shape[0])

    def positions_at(self, t_us: npt.ArrayLike) -> F64:
        """Positions at any times, shape (*t.shape, P, 2); held before/after the grid."""
        t = np.asarray(t_us, dtype=np.float64)
        grid = self.t_us.astype(np.float64)
        out = np.empty(t.shape + (self.count, 2))
        for i in range(self.count):
            for k in range(2):
                out[..., i, k] = np.interp(t, grid, self.xy_m[i, :, k])
        return out

    def circles_at(self, t_us: npt.ArrayLike) -> F64:
        """(x, y, radius) of every person at the times, shape (*t.shape, P, 3): for raycast."""
        xy = self.positions_at(t_us)
        r = np.full(xy.shape[:-1] + (1,), self.radius_m)
        return np.concatenate([xy, r], axis=-1)


# ------------------------------------------------------------------------------ geometry
class Walls:
    """Distances from points and paths to a set of wall segments (N, 4) (small N: per call)."""

    def __init__(self, segs: F64) -> None:
        s = np.asarray(segs, dtype=np.float64).reshape(-1, 4)
        self.ax, self.ay, self.bx, self.by = (s[:, i].copy() for i in range(4))
        self.ex, self.ey = self.bx - self.ax, self.by - self.ay
        self.ee = np.maximum(self.ex * self.ex + self.ey * self.ey, 1e-300)
        self.cx = np.concatenate([self.ax, self.bx])  # every wall end point
        self.cy = np.concatenate([self.ay, self.by])
        corners = s.reshape(-1, 2)
        self.lo, self.hi = corners.min(axis=0), corners.max(axis=0)  # bounding box

    def dist(self, px: float, py: float) -> float:
        """Distance of the point p to the nearest wall."""
        t = np.clip(((px - self.ax) * self.ex + (py - self.ay) * self.ey) / self.ee, 0.0, 1.0)
        dx = self.ax + t * self.ex - px
        dy = self.ay + t * self.ey - py
        return float(np.sqrt((dx * dx + dy * dy).min()))

    def clearance(self, px: float, py: float, qx: float, qy: float) -> float:
        """Smallest distance between the path p-q and any wall; 0 where it touches or crosses
        one."""
        ux, uy = qx - px, qy - py
        d1 = ux * (self.ay - py) - uy * (self.ax - px)  # which side of p-q each wall end is on
        d2 = ux * (self.by - py) - uy * (self.bx - px)
        d3 = self.ex * (py - self.ay) - self.ey * (px - self.ax)  # which side of each wall p, q
        d4 = self.ex * (qy - self.ay) - self.ey * (qx - self.ax)
        if np.any((d1 * d2 <= 0.0) & (d3 * d4 <= 0.0)):
            return 0.0
        ends = min(self.dist(px, py), self.dist(qx, qy))
        uu = ux * ux + uy * uy
        if uu == 0.0:
            return ends
        t = np.clip(((self.cx - px) * ux + (self.cy - py) * uy) / uu, 0.0, 1.0)
        dx = px + t * ux - self.cx
        dy = py + t * uy - self.cy
        return float(min(ends, np.sqrt((dx * dx + dy * dy).min())))


def _draw_waypoint(rng: np.random.Generator, walls: Walls, prev: tuple[float, float],
                   min_leg_m: float, radius_m: float, tries: int = MAX_TRIES,
                   away_from: tuple[float, float] | None = None) -> F64 | None:
    """A waypoint for a leg from prev (heading away from the point away_from, if given)."""
    for _ in range(tries):
        p = rng.uniform(walls.lo, walls.hi)
        x, y = float(p[0]), float(p[1])
        if math.hypot(x - prev[0], y - prev[1]) < min_leg_m:
            continue
        if away_from is not None:
            ax, ay = prev[0] - away_from[0], prev[1] - away_from[1]
            lx, ly = x - prev[0], y - prev[1]
            if ax * lx + ay * ly < REPLAN_COS * math.hypot(ax, ay) * math.hypot(lx, ly):
                continue
        if walls.dist(x, y) < WAYPOINT_CLEAR_M:
            continue
        if walls.clearance(prev[0], prev[1], x, y) < radius_m + PATH_MARGIN_M:
            continue
        return np.asarray(p, dtype=np.float64)
    return None


# ------------------------------------------------------------------------------ walking
class _Walker:
    """One person, stepped along the grid (rx, ry: the robot's true position at each node)."""

    def __init__(self, walls: Walls, rng: np.random.Generator, start_from: tuple[float, float],
                 step_m: float, radius_m: float, keep_off_m: float) -> None:
        self.walls, self.rng, self.step, self.keep_off = walls, rng, step_m, keep_off_m
        self.radius = radius_m
        self.clear = radius_m + PATH_MARGIN_M
        start = _draw_waypoint(rng, walls, start_from, START_AWAY_M, radius_m)
        if start is None:
            raise ValueError("no free floor for a person in this world (people must be 0)")
        self.x, self.y = float(start[0]), float(start[1])
        self.wall_lb = walls.dist(self.x, self.y)  # a lower bound of the distance to the walls
        self.waypoints = [start]
        self.pause_s = 0.0
        self.off_path = False  # stepped off the leg (out of the robot's way): check it again
        self.side = 1.0  # the side a person last went round the robot on
        self.held_s = 0.0  # how long they have been near the robot
        self.n_evade = self.n_detour = self.n_wait = self.n_replan = 0
        if not self._next_target(tries=MAX_TRIES):
            raise ValueError("no free floor for a person to walk to in this world")

    def _next_target(self, tries: int, away_from: tuple[float, float] | None = None) -> bool:
        new = _draw_waypoint(self.rng, self.walls, (self.x, self.y), MIN_LEG_M, self.radius,
                             tries, away_from)
        if new is None:
            return False
        self.tx, self.ty = float(new[0]), float(new[1])
        self.waypoints.append(new)
        return True

    def _move(self, qx: float, qy: float, d_m: float) -> None:
        self.x, self.y = qx, qy
        self.wall_lb -= d_m

    def _try(self, ux: float, uy: float, rx: float, ry: float, min_rob_m: float) -> bool:
        """Step off the way along the unit vector u if that ends at least min_rob_m from the
        robot and keeps clear of every wall."""
        qx, qy = self.x + self.step * ux, self.y + self.step * uy
        if math.hypot(qx - rx, qy - ry) < min_rob_m:
            return False
        if self.wall_lb - self.step < self.clear:  # near a wall: check this step exactly
            c = self.walls.clearance(self.x, self.y, qx, qy)
            if c < self.clear:
                return False
            self.wall_lb = c + self.step  # q is on the path: c bounds its distance too
        self._move(qx, qy, self.step)
        self.off_path = True
        return True

    @staticmethod
    def _turned(ax: float, ay: float, turns: tuple[float, ...]) -> list[tuple[float, float]]:
        norm = math.hypot(ax, ay) or 1.0
        return [((math.cos(a) * ax - math.sin(a) * ay) / norm,
                 (math.sin(a) * ax + math.cos(a) * ay) / norm) for a in turns]

    def step_to(self, rx: float, ry: float, dt_s: float) -> None:
        if self.held_s >= REPLAN_AFTER_S:  # held up by the robot: go somewhere else instead
            self.held_s = 0.0
            if self._next_target(tries=400, away_from=(rx, ry)):
                self.n_replan += 1
                self.off_path = False  # the new leg starts here and is clear
        q, h = math.pi / 4, math.pi / 2
        d_rob = math.hypot(self.x - rx, self.y - ry)
        self.held_s = self.held_s + dt_s if d_rob < self.keep_off + NEAR_EXTRA_M else 0.0
        if d_rob < self.keep_off:  # the robot came too close: step out of its way
            self.n_evade += 1
            ax, ay = (self.x - rx, self.y - ry) if d_rob > 0.0 else (self.tx - self.x, 1.0)
            for ux, uy in self._turned(ax, ay, (0.0, q, -q, h, -h)):
                if self._try(ux, uy, rx, ry, d_rob + 1e-9):
                    return
            return  # against a wall: stand
        if self.pause_s > 0.0:
            self.pause_s -= dt_s
            return
        dx, dy = self.tx - self.x, self.ty - self.y
        d = math.hypot(dx, dy)
        arrived = d <= self.step
        qx, qy = (self.tx, self.ty) if arrived else (self.x + self.step * dx / d,
                                                     self.y + self.step * dy / d)
        if math.hypot(qx - rx, qy - ry) < self.keep_off:  # would walk into the robot: go round
            for sd in (self.side, -self.side):
                for ux, uy in self._turned(dx, dy, (sd * q, sd * h)):
                    if self._try(ux, uy, rx, ry, self.keep_off):
                        self.side = sd
                        self.n_detour += 1
                        return
            self.n_wait += 1  # no way round (a narrow place): wait
            return
        if self.off_path:  # back on the way: is the straight path to the target still clear?
            self.off_path = False
            if self.walls.clearance(self.x, self.y, self.tx, self.ty) < self.clear:
                if not self._next_target(tries=400):
                    self.off_path = True  # nowhere to go from here: stand, try again
                return
        self._move(qx, qy, min(d, self.step))
        if arrived:
            self.pause_s = float(self.rng.uniform(0.0, PAUSE_MAX_S))
            if not self._next_target(tries=MAX_TRIES):
                raise ValueError("a person found no next waypoint (too little free floor)")


def simulate_people(segs: F64, grid_t_us: I64, robot_xy: F64, seed_seq: np.random.SeedSequence,
                    count: int, speed_m_s: float, radius_m: float, keep_off_m: float) -> People:
    """`count` people walking on the grid (robot_xy (T, 2): the robot's true position there).
    segs: the true walls. Person i draws from seed_seq.spawn(count)[i]."""
    n = grid_t_us.shape[0]
    xy = np.zeros((count, n, 2))
    dt_s = PEOPLE_DT_US * 1e-6
    rxs, rys = robot_xy[:, 0].tolist(), robot_xy[:, 1].tolist()
    walls = Walls(segs)
    walkers = []
    start = (float(robot_xy[0, 0]), float(robot_xy[0, 1]))
    for i, ss in enumerate(seed_seq.spawn(count) if count else []):
        w = _Walker(walls, np.random.default_rng(ss), start, speed_m_s * dt_s, radius_m,
                    keep_off_m)
        row = [(w.x, w.y)]
        for k in range(1, n):
            w.step_to(rxs[k], rys[k], dt_s)
            row.append((w.x, w.y))
        xy[i] = row
        walkers.append(w)
    return People(np.asarray(grid_t_us, dtype=np.int64).copy(), xy, float(radius_m),
                  waypoints=[np.asarray(w.waypoints, dtype=np.float64) for w in walkers],
                  evade_steps=sum(w.n_evade for w in walkers),
                  detour_steps=sum(w.n_detour for w in walkers),
                  wait_steps=sum(w.n_wait for w in walkers),
                  replans=sum(w.n_replan for w in walkers))
