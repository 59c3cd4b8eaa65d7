"""A hand-written goal-directed controller for the point-mass maze: the "oracle-ish" upper bound.

It knows the map: rooms are joined by four doors (the gaps between the dividers and the outer walls),
so it drives through the doors of a shortest room path with a PD law, then brakes onto the target.
Zero-shot scores are read between a random policy (the floor) and this controller (a ceiling that no
learned policy is expected to beat by much on the sparse reach rewards).
"""

from __future__ import annotations

from collections import deque

import numpy as np

from fbperl.envs.maze import REACH_TARGETS

ROOMS = ("top_left", "top_right", "bottom_left", "bottom_right")
# door centres between neighbouring rooms (the gap is 0.21..0.27 from the centre line)
DOORS: dict[frozenset, tuple[float, float]] = {
    frozenset(("top_left", "top_right")): (0.0, 0.24),
    frozenset(("bottom_left", "bottom_right")): (0.0, -0.24),
    frozenset(("top_left", "bottom_left")): (-0.24, 0.0),
    frozenset(("top_right", "bottom_right")): (0.24, 0.0),
}
DOOR_REACHED = 0.02


def room_of(xy) -> str:
    return f"{'top' if xy[1] >= 0 else 'bottom'}_{'right' if xy[0] >= 0 else 'left'}"


def room_path(start: str, goal: str) -> list[str]:
    """Shortest sequence of rooms from ``start`` to ``goal`` (breadth-first over the doors)."""
    previous, queue = {start: None}, deque([start])
    while queue:
        room = queue.popleft()
        for door in DOORS:
            if room in door:
                (other,) = door - {room}
                if other not in previous:
                    previous[other] = room
                    queue.append(other)
    path, room = [], goal
    while room is not None:
        path.append(room)
        room = previous[room]
    return path[::-1]


class MazeController:
    """PD control to a waypoint list (doors, then the target): ``act(obs) -> action`` in [-1, 1]^2."""

    def __init__(self, target_xy, kp: float = 30.0, kd: float = 6.0):
        self.target = np.asarray(target_xy, dtype=np.float64)
        self.kp, self.kd = kp, kd
        self.waypoints: list[np.ndarray] | None = None

    def reset(self, obs) -> None:
        rooms = room_path(room_of(obs[:2]), room_of(self.target))
        self.waypoints = [np.asarray(DOORS[frozenset(pair)]) for pair in zip(rooms, rooms[1:])] + [self.target]

    def act(self, obs) -> np.ndarray:
        if self.waypoints is None:
            self.reset(obs)
        position, velocity = np.asarray(obs[:2], np.float64), np.asarray(obs[2:4], np.float64)
        while len(self.waypoints) > 1 and np.linalg.norm(self.waypoints[0] - position) < DOOR_REACHED:
            self.waypoints.pop(0)
        return np.clip(self.kp * (self.waypoints[0] - position) - self.kd * velocity, -1.0, 1.0)


def controller_returns(task: str, episodes: int = 10, seed: int = 0) -> np.ndarray:
    """Undiscounted returns of the controller on a maze reach task, from the task's own starts."""
    from fbperl.envs import make_env

    returns = np.zeros(episodes)
    for episode in range(episodes):
        env = make_env("point_mass_maze", task, seed=seed * 1000 + episode)
        obs, done = env.reset(), False
        controller = MazeController(REACH_TARGETS[task])
        while not done:
            obs, reward, done = env.step(controller.act(obs))
            returns[episode] += reward
        env.close()
    return returns
