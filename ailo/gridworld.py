"""The grid world of the paper's Appendix A.3: a tiny built-in task where the advisor is visible.

The agent lives on an ``n x n`` grid and observes its cell in thermometer code,
``[x >= 1, ..., x >= n-1, y >= 1, ..., y >= n-1]`` (2(n-1) numbers): the Hamming distance between two
codes is the grid's L1 distance, so RED's random features, fit on only 5 transitions, score a
transition by how many moves it is from the expert's. Eight discrete actions: the four axis moves E, N, W, S and the four diagonal moves NE, NW, SW, SE.

* e-MDP (mismatch ``none``): all eight moves work, so the expert walks the main diagonal from
  ``(0, 0)`` to ``(n-1, n-1)`` in ``n - 1`` steps.
* l-MDP (mismatch ``nodiag``): a diagonal move is infeasible, the agent stays where it is. Only the
  4-neighbour moves change the state, so no learner can reproduce a single expert transition. The
  eight actions remain, so the learner has a move that stands still on every cell.
* l-MDP (mismatch ``axis``): the action set holds only the four axis moves E, N, W, S (the paper's
  wording: the learner "is restricted to only horizontal and vertical movements"). A move into the
  grid's edge still leaves the agent where it is, so it can stand still only at the edges.

Reward (never shown to an imitation algorithm): ``+1`` on reaching the goal cell, which ends the
episode. The time limit is ``4 (n - 1)`` steps, so an l-MDP agent has room to reach the goal along
a staircase. The expert's return is 1 and a learner's normalized return is its success rate.
"""

from __future__ import annotations

import gymnasium as gym
import numpy as np

#: (dx, dy) of each action: E, N, W, S, NE, NW, SW, SE.
MOVES = np.array([(1, 0), (0, 1), (-1, 0), (0, -1), (1, 1), (-1, 1), (-1, -1), (1, -1)], dtype=np.int64)
DIAGONAL = np.array([False, False, False, False, True, True, True, True])


class GridWorld(gym.Env):
    """Deterministic ``n x n`` grid. ``allow_diagonal``: a diagonal action moves diagonally (else it
    leaves the agent where it is); ``axis_only``: the action set holds the four axis moves only (then no
    diagonal action exists, whatever ``allow_diagonal`` says)."""

    metadata = {"render_modes": []}

    def __init__(self, size: int = 6, allow_diagonal: bool = True, axis_only: bool = False):
        if size < 2:
            raise ValueError("grid size must be at least 2")
        self.size = int(size)
        self.axis_only = bool(axis_only)
        self.allow_diagonal = bool(allow_diagonal) and not self.axis_only
        self.observation_space = gym.spaces.Box(0.0, 1.0, shape=(2 * (self.size - 1),), dtype=np.float64)
        self.action_space = gym.spaces.Discrete(int((~DIAGONAL).sum()) if self.axis_only else len(MOVES))
        self.max_episode_steps = 4 * (self.size - 1)
        self.pos = np.zeros(2, dtype=np.int64)

    # -- dynamics ---------------------------------------------------------------------------------
    def next_cell(self, cell: np.ndarray, action: int) -> np.ndarray:
        """The cell reached from ``cell`` by ``action`` under this MDP's dynamics."""
        if DIAGONAL[action] and not self.allow_diagonal:
            return cell.copy()
        return np.clip(cell + MOVES[action], 0, self.size - 1)

    def obs_of(self, cell: np.ndarray) -> np.ndarray:
        levels = np.arange(1, self.size)
        return np.concatenate([cell[0] >= levels, cell[1] >= levels]).astype(np.float64)

    def cell_of(self, obs: np.ndarray) -> np.ndarray:
        obs = np.rint(np.asarray(obs)).astype(np.int64)
        return np.array([obs[: self.size - 1].sum(), obs[self.size - 1:].sum()], dtype=np.int64)

    def reset(self, *, seed=None, options=None):
        super().reset(seed=seed)
        self.pos = np.zeros(2, dtype=np.int64)
        return self.obs_of(self.pos), {}

    def step(self, action):
        self.pos = self.next_cell(self.pos, int(action))
        at_goal = bool(self.pos[0] == self.size - 1 and self.pos[1] == self.size - 1)
        return self.obs_of(self.pos), float(at_goal), at_goal, False, {}

    # -- state capture for exact resume ---------------------------------------------------------
    def get_state(self) -> dict:
        return {"pos": [int(v) for v in self.pos]}

    def set_state_dict(self, state: dict) -> None:
        self.pos = np.asarray(state["pos"], dtype=np.int64)

    def expert_action(self, obs: np.ndarray) -> int:
        """The e-MDP expert: step diagonally towards the goal (NE), or along the edge if on it."""
        cell = self.cell_of(obs)
        dx = int(cell[0] < self.size - 1)
        dy = int(cell[1] < self.size - 1)
        for a, move in enumerate(MOVES):
            if move[0] == dx and move[1] == dy:
                return a
        return 0


class DiagonalExpert:
    """The scripted e-MDP expert of the grid world, with the policy interface of :mod:`ailo.nets`."""

    discrete = True
    def __init__(self, size: int = 6):
        self.env = GridWorld(size)
        self.obs_dim = 2 * (size - 1)

    applied_differs = False

    @staticmethod
    def applied_np(raw):
        return raw

    def act_np(self, obs: np.ndarray, rng=None):
        act = np.array([self.env.expert_action(o) for o in np.atleast_2d(obs)], dtype=np.int64)
        return act, np.zeros(len(act))
