"""The package as users install it: a wheel (not an editable install) in a fresh venv, run
from a directory outside the source tree. Slow (it builds the wheel): `-m 'not slow'` skips it."""

import os
import shutil
import subprocess
import sys
import sysconfig
import venv
from pathlib import Path

import pytest

from conftest import MISSIONS, ROOT

pytestmark = pytest.mark.slow


def test_wheel_installs_and_runs_outside_the_source_tree(tmp_path):
    wheels = tmp_path / "wheels"
    subprocess.run([sys.executable, "-m", "pip", "wheel", "-q", "--no-deps", "-w", str(wheels),
                    str(ROOT)], check=True, capture_output=True)
    (wheel,) = wheels.glob("mtlc-*.whl")
    env_dir = tmp_path / "venv"
    venv.create(env_dir, with_pip=False)  # this pip installs into it (--python)
    py = env_dir / "bin" / "python"
    # mtlc itself from the wheel; its dependencies from this interpreter's site-packages
    # (a path line in a .pth file: the editable install's finder there is not loaded)
    site = subprocess.run([str(py), "-c", "import sysconfig; print(sysconfig.get_paths()['purelib'])"],
                          check=True, capture_output=True, text=True).stdout.strip()
    Path(site, "deps.pth").write_text(sysconfig.get_paths()["purelib"] + "\n")
    subprocess.run([sys.executable, "-m", "pip", "--python", str(py), "install", "-q",
                    "--no-deps", "--no-index", str(wheel)], check=True, capture_output=True)
    work = tmp_path / "elsewhere"
    work.mkdir()
    shutil.copy(MISSIONS / "hop.mtl", work)
    env = {k: v for k, v in os.environ.items() if k not in ("PYTHONPATH",)}
    where = subprocess.run([str(py), "-c", "import mtlc, mtlc.grammars; print(mtlc.__file__)"],
                           cwd=work, env=env, check=True, capture_output=True, text=True)
    assert where.stdout.startswith(str(env_dir)), where.stdout
    # every module of the source tree is in the wheel (a subpackage missing from pyproject's
    # `packages` would only fail when a user reaches it)
    modules = sorted(".".join(p.relative_to(ROOT).with_suffix("").parts).removesuffix(".__init__")
                     for p in (ROOT / "mtlc").rglob("*.py"))
    imported = subprocess.run([str(py), "-c", "import importlib, sys\n"
                               "for m in sys.argv[1:]: importlib.import_module(m)", *modules],
                              cwd=work, env=env, capture_output=True, text=True)
    assert imported.returncode == 0, imported.stderr
    mtlc = str(env_dir / "bin" / "mtlc")
    for args in (["check", "hop.mtl"], ["solve", "hop.mtl", "-q", "--json", "hop.json"],
                 ["export", "hop.json", "-f", "setpoints,crazyswarm", "-o", "out"]):
        run = subprocess.run([mtlc, *args], cwd=work, env=env, capture_output=True, text=True)
        assert run.returncode == 0, run.stdout + run.stderr
    assert (work / "hop.json").exists() and (work / "out" / "q.setpoints.csv").exists()
