"""ailo: imitation learning from observations under transition-model disparity.

The core library: tasks and dynamics mismatch, networks, MaxEnt PPO, RED, reward networks,
the algorithms (AILO and its baselines) and the HDF5 demonstration schema. It never imports the
pipeline stages (``ailo.stages``) or the command line (``ailo.cli``), which sit above it.
"""

__version__ = "0.1.0"

import importlib.abc as _abc  # noqa: E402
import importlib.util as _util  # noqa: E402
import sys as _sys  # noqa: E402
from pathlib import Path as _Path  # noqa: E402

from ailo.errors import AiloError  # noqa: E402


class _SourceLayout(_abc.MetaPathFinder):
    """In a source checkout the stages and the CLI live in the repository's top-level ``stages/``
    and ``cli/`` folders; installed, they are the subpackages ``ailo.stages`` and ``ailo.cli``. This
    finder makes a checkout import them under the installed names too (and only them)."""

    def __init__(self, root: _Path):
        self.root = root

    def find_spec(self, name, path=None, target=None):
        if name not in ("ailo.stages", "ailo.cli"):
            return None
        folder = self.root / name.split(".")[1]
        return _util.spec_from_file_location(name, folder / "__init__.py", submodule_search_locations=[str(folder)])


_here = _Path(__file__).resolve().parent
if not (_here / "stages").is_dir() and (_here.parent / "stages" / "__init__.py").is_file() \
        and (_here.parent / "pyproject.toml").is_file():
    _sys.meta_path.insert(0, _SourceLayout(_here.parent))    # ahead of an editable install of another checkout

from ailo.registration import register_envs as _register_envs  # noqa: E402

_register_envs()

__all__ = ["AiloError", "__version__"]
