"""Lost and found: the robot carried off (a kidnap) or switched on where nobody told it.

A kidnap lifts the robot at a given time and sets it down elsewhere: a teleport between two 1 ms
nodes of the ground truth, so the carry itself takes no time and turns no wheel (the encoders
count nothing for it). Standing, the robot has stopped before it is lifted and stands where it is
set down; driving, it keeps driving its script from the new place (its wheels turn as before), for
`kidnap_drive_s`, then stops.

A destination is valid when
  - it lies in the free space of the robot's own part of the world (reachable from where it is
    without passing through a wall: in the paper's room inside the arena) and at least
    CLEAR_M = 0.3 m from every wall;
  - from it the LRF sees at least MIN_WALLS walls along at least MIN_WALL_SEEN_M each (by beams
    longer than MIN_RANGE_M, the extractor's near cut), two of them at least MIN_PAIR_ANGLE_RAD
    (20 deg) from parallel (two such walls are what fixes a pose);
  - driving, the whole path the robot drives from it stays CLEAR_M from every wall.

`plan_kidnap` resolves a kidnap of the SimConfig (a given distance and turn, the direction given or
the first valid one; or all three drawn) into a `Carry`, and `random_start` draws a valid start
pose for a power-on at an unknown pose. Both draw a fixed amount from their stream whatever they
use, so the simulator's streams stay independent (scenario.SOURCES).
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Any

import numpy as np
import numpy.typing as npt

from lineloc.sim import lrf
from lineloc.sim.worlds import raycast_index

F64 = npt.NDArray[np.float64]
Pose = tuple[float, float, float]

CLEAR_M = 0.3  # a destination (and a driven path from it) this far from every wall at least
MIN_WALLS = 2  # walls the LRF must see from a destination
MIN_WALL_SEEN_M = 0.5  # ... along at least this much of each
MIN_RANGE_M = 0.40  # ... by beams at least this long (the extractor drops nearer points:
#                     lines.min_range_m, the paper's 40 cm)
MIN_PAIR_ANGLE_RAD = 0.35  # two of them this far from parallel (reloc.min_pair_angle_rad)
DIST_RANGE_M = (0.3, 3.0)  # a random kidnap's distance, uniform
TURN_RANGE_DEG = (10.0, 180.0)  # its turn, uniform in size, either way
DIR_STEP_DEG = 15.0  # a given kidnap without a direction: directions tried, this far apart
GRID_M = 0.1  # cell of the free-space grid (reachability)
MAX_TRIES = 400  # random draws before giving up (each stream draws this many, always)


def compose(a: Pose | F64, b: F64) -> F64:
    """a (+) b: poses b (..., 3) given in the frame of pose a, in a's parent frame."""
    bb = np.asarray(b, dtype=np.float64)
    c, s = math.cos(a[2]), math.sin(a[2])
    return np.stack([a[0] + c * bb[..., 0] - s * bb[..., 1],
                     a[1] + s * bb[..., 0] + c * bb[..., 1], a[2] + bb[..., 2]], axis=-1)


def relative(a: Pose | F64, b: F64) -> F64:
    """a^-1 (+) b: poses b (..., 3) in the frame of pose a."""
    bb = np.asarray(b, dtype=np.float64)
    c, s = math.cos(a[2]), math.sin(a[2])
    dx, dy = bb[..., 0] - a[0], bb[..., 1] - a[1]
    return np.stack([c * dx + s * dy, -s * dx + c * dy, bb[..., 2] - a[2]], axis=-1)


def wall_distance(points_xy: npt.ArrayLike, segs: F64) -> F64:
    """Distance of each point (K, 2) to the nearest wall (exact)."""
    p = np.asarray(points_xy, dtype=np.float64).reshape(-1, 2)
    s = np.asarray(segs, dtype=np.float64).reshape(-1, 4)
    out = np.full(p.shape[0], np.inf)
    step = max(1, 65536 // max(1, s.shape[0]))
    a, e = s[None, :, :2], (s[:, 2:] - s[:, :2])[None]
    ee = np.maximum(np.sum(e * e, axis=-1), 1e-300)
    for k in range(0, p.shape[0], step):
        q = p[k:k + step, None, :]
        t = np.clip(np.sum((q - a) * e, axis=-1) / ee, 0.0, 1.0)
        d = q - (a + t[..., None] * e)
        out[k:k + step] = np.sqrt(np.min(np.sum(d * d, axis=-1), axis=1))
    return out


class FreeSpace:
    """The part of a world's floor reachable from a point while keeping clear_m off the walls.

    A grid of GRID_M cells; a cell is free when its centre is at least clear_m - GRID_M/sqrt(2)
    from every wall (so any point clear_m off the walls lies in a free cell, and a gap narrower
    than about 2 * clear_m cannot be passed), and the region is the free cells connected to the
    start's (4-neighbourhood flood fill)."""

    def __init__(self, segs: F64, start_xy: tuple[float, float], clear_m: float = CLEAR_M,
                 cell_m: float = GRID_M) -> None:
        self.segs = np.asarray(segs, dtype=np.float64).reshape(-1, 4)
        self.clear_m, self.cell_m = clear_m, cell_m
        pts = self.segs.reshape(-1, 2)
        self.lo = pts.min(axis=0) - cell_m
        hi = pts.max(axis=0) + cell_m
        self.shape = tuple(int(v) for v in np.ceil((hi - self.lo) / cell_m).astype(int))
        gx = self.lo[0] + cell_m * (np.arange(self.shape[0]) + 0.5)
        gy = self.lo[1] + cell_m * (np.arange(self.shape[1]) + 0.5)
        cx, cy = np.meshgrid(gx, gy, indexing="ij")
        d = wall_distance(np.stack([cx.ravel(), cy.ravel()], axis=1), self.segs)
        free = (d >= clear_m - cell_m / math.sqrt(2.0)).reshape(self.shape)
        reach = np.zeros_like(free)
        i0 = self._cell(np.asarray([start_xy], dtype=np.float64))
        if i0 is None or not free[i0[0][0], i0[1][0]]:
            raise ValueError(f"the start {start_xy} is not {clear_m} m clear of the walls")
        reach[i0[0][0], i0[1][0]] = True
        while True:  # flood fill: grow by one cell in each direction until nothing changes
            grow = reach.copy()
            grow[1:, :] |= reach[:-1, :]
            grow[:-1, :] |= reach[1:, :]
            grow[:, 1:] |= reach[:, :-1]
            grow[:, :-1] |= reach[:, 1:]
            grow &= free
            if np.array_equal(grow, reach):
                break
            reach = grow
        self.region = reach
        idx = np.argwhere(reach)
        self.region_lo = self.lo + cell_m * idx.min(axis=0)
        self.region_hi = self.lo + cell_m * (idx.max(axis=0) + 1)

    def _cell(self, xy: F64) -> tuple[npt.NDArray[np.int64], npt.NDArray[np.int64]] | None:
        ij = np.floor((xy - self.lo) / self.cell_m).astype(np.int64)
        if np.any(ij < 0) or np.any(ij[:, 0] >= self.shape[0]) or np.any(ij[:, 1] >= self.shape[1]):
            return None
        return ij[:, 0], ij[:, 1]

    def contains(self, points_xy: npt.ArrayLike) -> npt.NDArray[np.bool_]:
        """Each point (K, 2): in the region and clear_m off every wall (exact distance)."""
        p = np.asarray(points_xy, dtype=np.float64).reshape(-1, 2)
        out = np.zeros(p.shape[0], dtype=bool)
        ij = np.floor((p - self.lo) / self.cell_m).astype(np.int64)
        inside = ((ij >= 0) & (ij < np.asarray(self.shape))).all(axis=1)
        out[inside] = self.region[ij[inside, 0], ij[inside, 1]]
        if np.any(out):
            out[out] = wall_distance(p[out], self.segs) >= self.clear_m
        return out


def walls_in_view(segs: F64, pose: Pose, mount: Pose = (0.0, 0.0, 0.0),
                  max_range_m: float = 8.1825) -> dict[int, float]:
    """The walls the LRF (361 beams over 180 deg, at `mount` in the robot frame) sees from
    `pose` by beams of MIN_RANGE_M and more: row -> the length along the wall between its
    outermost hit points."""
    sensor = compose(pose, np.asarray(mount, dtype=np.float64))
    ang = lrf.START_ANGLE_RAD + lrf.INCREMENT_RAD * np.arange(lrf.N_BEAMS)
    r, idx = raycast_index(segs, sensor, ang, max_range_m)
    out: dict[int, float] = {}
    ok = (idx >= 0) & (r >= MIN_RANGE_M)
    if not np.any(ok):
        return out
    phi = sensor[2] + ang[ok]
    hx, hy = sensor[0] + r[ok] * np.cos(phi), sensor[1] + r[ok] * np.sin(phi)
    for i in np.unique(idx[ok]):
        s = segs[i]
        ux, uy = s[2] - s[0], s[3] - s[1]
        n = math.hypot(ux, uy)
        m = idx[ok] == i
        along = ((hx[m] - s[0]) * ux + (hy[m] - s[1]) * uy) / n
        out[int(i)] = float(np.ptp(along)) if along.size > 1 else 0.0
    return out


def view_ok(segs: F64, pose: Pose, mount: Pose = (0.0, 0.0, 0.0),
            max_range_m: float = 8.1825) -> bool:
    """At least MIN_WALLS walls seen along MIN_WALL_SEEN_M, two of them non-parallel."""
    seen = [i for i, ln in walls_in_view(segs, pose, mount, max_range_m).items()
            if ln >= MIN_WALL_SEEN_M]
    if len(seen) < MIN_WALLS:
        return False
    s = np.asarray(segs, dtype=np.float64)[seen]
    a = np.arctan2(s[:, 3] - s[:, 1], s[:, 2] - s[:, 0])
    d = np.abs((a[:, None] - a[None, :] + 0.5 * np.pi) % np.pi - 0.5 * np.pi)
    return bool(np.any(d >= MIN_PAIR_ANGLE_RAD))


@dataclass(frozen=True)
class Carry:
    """One kidnap, resolved: at t_us the robot is taken from pose_from and set down at pose_to."""

    t_us: int  # robot clock; the truth's nodes from here on are moved
    t_s: float  # the same, seconds after cycle 0
    pose_from: Pose
    pose_to: Pose
    driving: bool
    random: bool

    @property
    def dist_m(self) -> float:
        return math.hypot(self.pose_to[0] - self.pose_from[0], self.pose_to[1] - self.pose_from[1])

    @property
    def turn_rad(self) -> float:
        d = self.pose_to[2] - self.pose_from[2]
        return float((d + math.pi) % (2.0 * math.pi) - math.pi)

    def to_meta(self) -> dict[str, Any]:
        """What an evaluation needs to know (log.meta["scenario"]["kidnap"])."""
        dx, dy = self.pose_to[0] - self.pose_from[0], self.pose_to[1] - self.pose_from[1]
        return {
            "t_us": self.t_us, "t_s": self.t_s,
            "from": [float(v) for v in self.pose_from], "to": [float(v) for v in self.pose_to],
            "dist_m": self.dist_m, "turn_deg": math.degrees(self.turn_rad),
            "dir_deg": math.degrees(math.atan2(dy, dx)),
            "mode": "driving" if self.driving else "standing", "random": self.random,
        }


def _destination_ok(space: FreeSpace, segs: F64, dest: Pose, rel_path: F64 | None,
                    mount: Pose, max_range_m: float) -> bool:
    if not space.contains([dest[:2]])[0]:
        return False
    if rel_path is not None and rel_path.shape[0]:
        path = compose(dest, rel_path)
        if not np.all(space.contains(path[:, :2])):
            return False
    return view_ok(segs, dest, mount, max_range_m)


def _directions(first_rad: float) -> list[float]:
    """first_rad, then +-DIR_STEP_DEG, +-2 DIR_STEP_DEG, ... round the compass."""
    n = int(round(360.0 / DIR_STEP_DEG))
    steps = [0] + [sg * k for k in range(1, n // 2 + 1) for sg in (1, -1)]
    return [first_rad + math.radians(DIR_STEP_DEG * k) for k in steps[:n]]


def _dest(pose_from: Pose, dist_m: float, turn_rad: float, dir_rad: float) -> Pose:
    return (pose_from[0] + dist_m * math.cos(dir_rad), pose_from[1] + dist_m * math.sin(dir_rad),
            pose_from[2] + turn_rad)


def plan_kidnap(segs: F64, pose_from: Pose, rel_path: F64 | None, u: F64, *, t_us: int,
                t_s: float, dist_m: float, turn_deg: float, dir_deg: float | None, random: bool,
                driving: bool, mount: Pose = (0.0, 0.0, 0.0),
                max_range_m: float = 8.1825) -> Carry:
    """Where the robot is set down.

    segs: the true walls; rel_path: the path it drives after the carry, relative to pose_from
    (driving; None standing); u: (MAX_TRIES, 4) uniforms (the random draws: distance, turn, its
    sign, direction; for each draw the directions round the compass from the drawn one are tried).
    Given (random False): the distance and turn as given, the direction given or the first valid
    of the robot's heading + 0, +15, -15, +30, ... deg. Raises ValueError when no valid
    destination is found."""
    space = FreeSpace(segs, (pose_from[0], pose_from[1]))
    if random:
        # the distance and the turn as drawn, the direction from its draw round the compass: so
        # the distances and turns stay spread over their ranges where few directions are valid
        (d0, d1), (t0, t1) = DIST_RANGE_M, TURN_RANGE_DEG
        for uu in u:
            dist = d0 + (d1 - d0) * float(uu[0])
            turn = math.radians(t0 + (t1 - t0) * float(uu[1])) * (1.0 if uu[2] < 0.5 else -1.0)
            for d in _directions(-math.pi + 2.0 * math.pi * float(uu[3])):
                dest = _dest(pose_from, dist, turn, d)
                if _destination_ok(space, segs, dest, rel_path, mount, max_range_m):
                    return Carry(t_us, t_s, pose_from, dest, driving, True)
        raise ValueError(f"no valid kidnap destination from {pose_from} in {u.shape[0]} draws")
    dirs = [math.radians(dir_deg)] if dir_deg is not None else _directions(pose_from[2])
    for d in dirs:
        dest = _dest(pose_from, dist_m, math.radians(turn_deg), d)
        if _destination_ok(space, segs, dest, rel_path, mount, max_range_m):
            return Carry(t_us, t_s, pose_from, dest, driving, False)
    raise ValueError(
        f"SimConfig.kidnap_*: no valid destination {dist_m} m / {turn_deg} deg from "
        f"({pose_from[0]:.2f}, {pose_from[1]:.2f}) at t = {t_s} s"
        + (f" in direction {dir_deg} deg" if dir_deg is not None else " in any direction")
        + f" ({CLEAR_M} m clear of the walls, {MIN_WALLS} walls in view"
        + (", the path driven from it clear" if rel_path is not None else "") + ")")


def random_start(segs: F64, region_from: tuple[float, float], u: F64,
                 mount: Pose = (0.0, 0.0, 0.0), max_range_m: float = 8.1825) -> Pose:
    """A valid pose (as a kidnap destination) in the part of the world reachable from
    region_from; u: (MAX_TRIES, 3) uniforms (x, y across the region's bounding box, heading)."""
    space = FreeSpace(segs, region_from)
    lo, hi = space.region_lo, space.region_hi
    for uu in u:
        pose = (float(lo[0] + (hi[0] - lo[0]) * uu[0]), float(lo[1] + (hi[1] - lo[1]) * uu[1]),
                float(-math.pi + 2.0 * math.pi * uu[2]))
        if _destination_ok(space, segs, pose, None, mount, max_range_m):
            return pose
    raise ValueError(f"no valid start pose found in {u.shape[0]} draws")
