"""``rl``: MaxEnt PPO on the l-MDP's true reward, the oracle upper reference (paper Table 5).

Expert training (``ailo train-expert``) is the same algorithm run in the e-MDP. It is the only
algorithm that reads ``Batch.env_reward``.
"""

from __future__ import annotations

import numpy as np

from ailo.algorithms.base import Algorithm
from ailo.rollout import Batch


class RL(Algorithm):
    name = "rl"
    requires = ()
    true_reward = True

    def reward(self, batch: Batch) -> np.ndarray:
        return batch.env_reward
