"""ailo: imitation learning from observations under transition-model disparity.

The core library: tasks and dynamics mismatch, networks, MaxEnt PPO, RED, reward networks,
the algorithms (AILO and its baselines) and the HDF5 demonstration schema. It never imports the
command-line layer (``cli``) or the pipeline stages (``stages``).
"""

__version__ = "0.1.0"

from ailo.errors import AiloError  # noqa: E402

__all__ = ["AiloError", "__version__"]
