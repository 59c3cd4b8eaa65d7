"""Point-mass maze: four rooms, four reach tasks, named goal positions (SPEC §5).

Geometry and dynamics live in ``assets/point_mass_maze.xml``. Observation =
(x, y, vx, vy). A reach task's reward is

    r = near · small_control,
    near = tolerance(‖p − g‖, bounds (0, 0.015), margin 0.015)          (gaussian, 0.1 at margin)
    small_control = (4 + mean_i tolerance(u_i, (0, 0), margin 1, 0 at margin, quadratic)) / 5

so a mass resting on the target with zero control earns 1 and full control scales it by 0.8.
"""

from __future__ import annotations

import collections
import functools
import math
from pathlib import Path

import fbperl.envs.simulator  # noqa: F401  (first: a clear error if dm_control cannot load)

# isort: split
import numpy as np
from dm_control import mujoco
from dm_control.suite import base, common

from fbperl.envs.domains import TaskBuild

ASSET_PATH = Path(__file__).parent / "assets" / "point_mass_maze.xml"

TARGET_RADIUS = 0.015  # where `near` is 1; also its margin (near = 0.1 at 2 · radius)
# A goal counts as reached within the radius where the reach reward's `near` term is 1.
GOAL_SUCCESS_RADIUS = TARGET_RADIUS

START_LOW = np.array([-0.29, 0.15])  # start: uniform in the top-left room
START_HIGH = np.array([-0.15, 0.29])

REACH_TARGETS: dict[str, tuple[float, float]] = {
    "reach_top_left": (-0.15, 0.15),
    "reach_top_right": (0.15, 0.15),
    "reach_bottom_left": (-0.15, -0.15),
    "reach_bottom_right": (0.15, -0.15),
}

_ROOM_SIGNS = {"top_left": (-1, 1), "top_right": (1, 1), "bottom_left": (-1, -1), "bottom_right": (1, -1)}


def _room_goals() -> dict[str, tuple[float, float]]:
    """Per room: its reach target (±.15, ±.15), the outer corner (±.25, ±.25), the inner corner (±.07, ±.07)."""
    goals: dict[str, tuple[float, float]] = {}
    for room, (sx, sy) in _ROOM_SIGNS.items():
        goals[room] = (0.15 * sx, 0.15 * sy)
        goals[f"{room}_outer_corner"] = (0.25 * sx, 0.25 * sy)
        goals[f"{room}_inner_corner"] = (0.07 * sx, 0.07 * sy)
    return goals


# Fixed goal set for goal-reaching evaluation; every point is reachable by the mass
# centre (|x|, |y| <= 0.29 and at least 0.03 from a divider's centre line).
GOALS: dict[str, tuple[float, float]] = _room_goals()


def goal_observation(xy) -> np.ndarray:
    """Observation of the mass at rest at `xy`: (x, y, 0, 0) as float32."""
    x, y = (float(v) for v in xy)
    return np.array([x, y, 0.0, 0.0], dtype=np.float32)


def goal_distance(obs, goal_xy) -> np.ndarray | float:
    """‖obs[..., :2] − goal‖ for one observation (float) or a batch (array)."""
    obs = np.asarray(obs, dtype=np.float64)
    distance = np.linalg.norm(obs[..., :2] - np.asarray(goal_xy, dtype=np.float64), axis=-1)
    return float(distance) if distance.ndim == 0 else distance


def goal_success(final_obs, goal_xy, radius: float = GOAL_SUCCESS_RADIUS) -> bool:
    """True when the final position is within `radius` (default 0.015) of the goal."""
    return bool(goal_distance(final_obs, goal_xy) <= radius)


class MazePhysics(mujoco.Physics):
    """Physics with the two quantities the maze tasks read."""

    def mass_position(self) -> np.ndarray:
        """World (x, y, z) of the sphere's centre (``named.data.geom_xpos["pointmass"]``, by index: 10x cheaper)."""
        try:
            index = self._mass_geom
        except AttributeError:
            index = self._mass_geom = self.model.name2id("pointmass", "geom")
        return self.data.geom_xpos[index]

    def distance_to(self, target_xyz: np.ndarray) -> float:
        """Euclidean distance from the sphere's centre to `target_xyz`: np.linalg.norm's sqrt(d · d), written out."""
        d = target_xyz - self.mass_position()
        return math.sqrt(d.dot(d))


@functools.lru_cache(maxsize=1)
def _compiled_physics() -> MazePhysics:
    """The maze MJCF compiled once per process (about 80 ms on one core), never stepped: a template."""
    return MazePhysics.from_xml_string(ASSET_PATH.read_text(), common.ASSETS)


def load_physics() -> MazePhysics:
    """A fresh maze physics (own MjModel and MjData): a copy of the once-compiled MJCF with dm_control's
    shared skybox / visual / material assets. A copy equals a new compilation (a test steps both) and
    costs a fraction of it, which matters to evaluations that build ~100 environments each time."""
    return _compiled_physics().copy(share_model=False)


class ReachTarget(base.Task):
    """Reach a fixed (x, y) from a start drawn uniformly in the top-left room."""

    def __init__(self, target_xy: tuple[float, float], random=None):
        # z = the mass's height, so the distance is purely planar
        self._target = np.array([target_xy[0], target_xy[1], 0.01])
        super().__init__(random=random)

    @property
    def target(self) -> np.ndarray:
        return self._target

    def initialize_episode(self, physics):
        """(x, y) ~ U([-0.29, -0.15] × [0.15, 0.29]) from the task's own RNG, zero velocity."""
        physics.data.qpos[:] = self.random.uniform(START_LOW, START_HIGH)
        super().initialize_episode(physics)

    def get_observation(self, physics):
        """position (x, y), velocity (vx, vy) — dm_control's dict order."""
        obs = collections.OrderedDict()
        obs["position"] = physics.position()
        obs["velocity"] = physics.velocity()
        return obs

    def get_reward(self, physics):
        """near(‖p − g‖) · (4 + mean tolerance(u))/5, see the module docstring."""
        small_control = (small_control_tolerance(physics.control()) + 4) / 5
        return near_tolerance(physics.distance_to(self._target)) * small_control


# The reward's two dm_control `tolerance` calls, written out for their fixed arguments: the same float64
# operations in the same order (so the same values, bit for bit: tests/envs/test_env_rewards.py), without
# the generic function's array checks and `np.where`s, which were a quarter of an environment step.
NEAR_SCALE = float(np.sqrt(-2 * np.log(0.1)))  # dm_control's gaussian sigmoid scale at value_at_margin 0.1


def near_tolerance(distance: float) -> float:
    """``rewards.tolerance(distance, bounds=(0, TARGET_RADIUS), margin=TARGET_RADIUS)`` (gaussian)."""
    distance = float(distance)
    if 0.0 <= distance <= TARGET_RADIUS:
        return 1.0
    d = (-distance if distance < 0.0 else distance - TARGET_RADIUS) / TARGET_RADIUS
    return float(np.exp(-0.5 * (d * NEAR_SCALE) ** 2))  # a scalar's ** 2 is C pow, as in dm_control


def small_control_tolerance(control) -> float:
    """``rewards.tolerance(control, margin=1, value_at_margin=0, sigmoid="quadratic").mean()``: 1 − u² per
    component inside (−1, 1), 0 outside, 1 at exactly 0, averaged."""
    values = []
    for u in np.asarray(control, dtype=np.float64).reshape(-1).tolist():
        if u == 0.0:
            values.append(1.0)
        else:
            scaled = abs(u)  # distance to the bound (0) / margin 1, times scale 1: exact
            values.append(1 - scaled * scaled if scaled < 1 else 0.0)  # an array's ** 2 is x * x in numpy
    if len(values) <= 2:  # np.mean of one or two values is (u0 [+ u1]) / n in float64: the same value, 10x cheaper
        return sum(values) / len(values)
    return float(np.mean(values))


def _reach_builder(target_xy: tuple[float, float]):
    def build(random) -> TaskBuild:
        physics = load_physics()
        physics.named.model.geom_pos["target"] = np.array([target_xy[0], target_xy[1], 0.01])  # drawn only
        return TaskBuild(physics, ReachTarget(target_xy, random=random), control_timestep=0.02)

    return build


TASK_BUILDERS = {name: _reach_builder(xy) for name, xy in REACH_TARGETS.items()}


# Where the mass centre can be: inside the outer walls, clear of the two dividers (half-thickness
# 0.02 plus the mass's 0.01 radius, with a millimetre to spare).
FREE_LIMIT = 0.27
DIVIDER_CLEARANCE = 0.031
DIVIDER_HALF_LENGTH = 0.18


def is_free_position(xy) -> bool:
    """True where the mass can rest without touching a wall or a divider."""
    x, y = float(xy[0]), float(xy[1])
    if abs(x) > FREE_LIMIT or abs(y) > FREE_LIMIT:
        return False
    reach = DIVIDER_HALF_LENGTH + DIVIDER_CLEARANCE
    on_east_west = abs(y) < DIVIDER_CLEARANCE and abs(x) < reach
    on_north_south = abs(x) < DIVIDER_CLEARANCE and abs(y) < reach
    return not (on_east_west or on_north_south)


def sample_free_position(rng: np.random.Generator) -> np.ndarray:
    """(x, y) uniform over the free floor of all four rooms (rejection sampling; ~85% accepted)."""
    while True:
        xy = rng.uniform(-FREE_LIMIT, FREE_LIMIT, size=2)
        if is_free_position(xy):
            return xy


# Walls as axis-aligned rectangles (x0, y0, x1, y1) in the arena plane, for drawing the maze.
# They mirror the box geoms of assets/point_mass_maze.xml (half-sizes 0.02 thick); a test checks it.
WALL_RECTANGLES: dict[str, tuple[float, float, float, float]] = {
    "wall_west": (-0.32, -0.3, -0.28, 0.3),
    "wall_south": (-0.3, -0.32, 0.3, -0.28),
    "wall_east": (0.28, -0.3, 0.32, 0.3),
    "wall_north": (-0.3, 0.28, 0.3, 0.32),
    "divider_east_west": (-0.18, -0.02, 0.18, 0.02),
    "divider_north_south": (-0.02, -0.18, 0.02, 0.18),
}
