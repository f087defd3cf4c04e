"""The wheel installs nothing but the `ailo` package (the repository's cli/ and stages/ become
ailo.cli and ailo.stages), and its console script works."""

import os
import subprocess
import sys
import sysconfig
import zipfile
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]


def test_the_wheel_holds_only_ailo_and_installs_into_a_fresh_venv(tmp_path):
    p = subprocess.run([sys.executable, "-m", "pip", "wheel", "--no-deps", "-q", "-w", str(tmp_path / "dist"), str(ROOT)],
                       capture_output=True, text=True, timeout=600)
    assert p.returncode == 0, p.stderr[-2000:]
    assert "warning" not in p.stderr.lower().replace("warning: location", ""), p.stderr
    (wheel,) = (tmp_path / "dist").glob("ailo-*.whl")
    names = zipfile.ZipFile(wheel).namelist()
    tops = {n.split("/")[0] for n in names}
    assert tops == {"ailo", f"{wheel.name.split('-')[0]}-{wheel.name.split('-')[1]}.dist-info"}, tops
    for module in ("ailo/cli/main.py", "ailo/stages/train.py", "ailo/algorithms/ailo.py"):
        assert module in names

    venv = tmp_path / "venv"
    subprocess.run([sys.executable, "-m", "venv", "--without-pip", str(venv)], check=True, timeout=120)
    purelib = Path(subprocess.run([str(venv / "bin" / "python"), "-c", "import sysconfig; print(sysconfig.get_paths()['purelib'])"],
                                  capture_output=True, text=True, check=True).stdout.strip())
    # the dependencies come from this environment; ailo itself only from the wheel
    (purelib / "deps.pth").write_text(sysconfig.get_paths()["purelib"] + "\n")
    with zipfile.ZipFile(wheel) as z:
        z.extractall(purelib)
    env = {k: v for k, v in os.environ.items() if k != "PYTHONPATH"}
    env["MUJOCO_GL"] = "egl"
    code = ("import importlib.util as u, ailo, ailo.cli.main, ailo.stages.train;"
            "print(ailo.__file__); print(u.find_spec('cli'), u.find_spec('stages'))")
    out = subprocess.run([str(venv / "bin" / "python"), "-c", code], capture_output=True, text=True, cwd=tmp_path,
                         env=env, timeout=300)
    assert out.returncode == 0, out.stderr[-2000:]
    first, second = out.stdout.strip().splitlines()
    assert first.startswith(str(purelib)) and second == "None None"


def test_setup_pins_releases_the_library_accepts():
    """scripts/setup.sh installs under constraints.txt; each pin names a dependency of pyproject.toml,
    is exact, and lies inside that dependency's range (a pin outside it would make setup fail)."""
    import tomllib

    from packaging.requirements import Requirement

    assert "-c constraints.txt" in (ROOT / "scripts" / "setup.sh").read_text()
    deps = {Requirement(d).name: Requirement(d) for d in
            tomllib.loads((ROOT / "pyproject.toml").read_text())["project"]["dependencies"]}
    pins = [Requirement(line) for line in (ROOT / "constraints.txt").read_text().splitlines()
            if line.strip() and not line.startswith("#")]
    assert {p.name for p in pins} >= {"mujoco", "gymnasium"}
    for pin in pins:
        assert pin.name in deps, f"{pin.name} is pinned but not a dependency"
        (spec,) = pin.specifier
        assert spec.operator == "==", pin
        assert deps[pin.name].specifier.contains(spec.version), (pin, deps[pin.name])
