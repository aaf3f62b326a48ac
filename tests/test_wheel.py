"""The wheel works outside the repository: built once, installed in a fresh venv, run from another folder.

``python -m build`` makes the sdist and, from it, the wheel (so the sdist is
complete too); ``twine check`` reads both. The wheel is installed with pip
into a new venv (``--no-deps``): the dependencies come from the running
environment's site-packages, made visible to the new venv by a ``.pth`` file,
without its editable install of pincal (whose finder would bring the checkout
back). So the venv has pincal only as the wheel put it there, and no
package registry is asked for anything: CI has the packages already, and the
test stays a matter of seconds (build with ``--no-isolation``).
"""

from __future__ import annotations

import os
import shutil
import subprocess
import sys
import sysconfig
import tarfile
import zipfile
from pathlib import Path

import pytest

from conftest import HIDE_SHARED, REPO, _NOT_COPIED

try:
    import tomllib
except ModuleNotFoundError:  # Python 3.10
    tomllib = None


def _version() -> str:
    """The version in the source (``pincal.__version__``), which pyproject.toml names as the package's."""
    if tomllib is not None:
        project = tomllib.loads((REPO / "pyproject.toml").read_text(encoding="utf-8"))
        assert project["tool"]["setuptools"]["dynamic"]["version"] == {"attr": "pincal.__version__"}
    text = (REPO / "src" / "pincal" / "__init__.py").read_text(encoding="utf-8")
    return next(line.split('"')[1] for line in text.splitlines() if line.startswith("__version__ ="))


@pytest.fixture(scope="module")
def dist(tmp_path_factory) -> Path:
    """sdist and wheel, built from a copy of the repository as a clone has it."""
    root = tmp_path_factory.mktemp("build")
    source = root / "pincal"
    shutil.copytree(REPO, source, ignore=_NOT_COPIED, symlinks=True)
    done = subprocess.run([sys.executable, "-m", "build", "--no-isolation", "--outdir", str(root / "dist"), str(source)],
                          capture_output=True, text=True, timeout=300)
    assert done.returncode == 0, done.stdout[-3000:] + done.stderr[-3000:]
    return root / "dist"


@pytest.fixture(scope="module")
def venv(dist, tmp_path_factory) -> Path:
    """A fresh venv (no pip of its own) holding the wheel; the running environment's packages visible."""
    folder = tmp_path_factory.mktemp("venv") / "venv"
    subprocess.run([sys.executable, "-m", "venv", "--without-pip", str(folder)], check=True, timeout=120)
    wheel = next(dist.glob("pincal-*.whl"))
    done = subprocess.run([sys.executable, "-m", "pip", "--python", str(folder / "bin" / "python"), "install",
                           "--no-deps", "--no-index", "--no-cache-dir", "--quiet", str(wheel)],
                          capture_output=True, text=True, timeout=300)
    assert done.returncode == 0, done.stderr[-3000:]
    ours = Path(sysconfig.get_paths(vars={"base": str(folder), "platbase": str(folder)})["purelib"])
    running = Path(sysconfig.get_paths()["purelib"])
    # The running site-packages as a path entry (its .pth files are not run), then its .pth files but the
    # editable install's: so pin's cmeel prefix is found, and pincal only as the wheel installed it.
    (ours / "00_pincal_test_dependencies.pth").write_text(f"{running}\n")
    for pth in running.glob("*.pth"):
        if "pincal" not in pth.name and "__editable__" not in pth.name:
            shutil.copy(pth, ours / pth.name)
    return folder


def _run(venv: Path, cwd: Path, *argv: str) -> subprocess.CompletedProcess:
    env = {k: v for k, v in os.environ.items() if k not in ("PYTHONPATH", "VIRTUAL_ENV")}
    env.update(HIDE_SHARED, PATH=f"{venv / 'bin'}{os.pathsep}{env.get('PATH', '')}")
    return subprocess.run(list(argv), cwd=cwd, env=env, capture_output=True, text=True, timeout=300)


def test_the_sdist_and_wheel_hold_the_package_data(dist):
    archive = zipfile.ZipFile(next(dist.glob("pincal-*.whl")))
    metadata = next(n for n in archive.namelist() if n.endswith(".dist-info/METADATA"))
    assert f"\nVersion: {_version()}\n" in archive.read(metadata).decode()  # the metadata's version is the source's
    wheel = archive.namelist()
    for name in ("pincal/robots/defaults.json", "pincal/robots/fanuc_r2000ic_165f.urdf", "pincal/robots/ros_ur5.urdf",
                 "pincal/data/talos.csv", "pincal/data/fr3.csv", "pincal/data/README.md",
                 "pincal/data/LICENSE-Apache-2.0.txt", "pincal/data/LICENSE-MIT-fr3.txt", "pincal/cli/main.py"):
        assert name in wheel, name
    with tarfile.open(next(dist.glob("pincal-*.tar.gz"))) as sdist:
        names = {n.split("/", 1)[1] for n in sdist.getnames() if "/" in n}
    assert {"data/talos.csv", "robots/defaults.json", "pyproject.toml", "README.md"} <= names
    done = subprocess.run([sys.executable, "-m", "twine", "check", "--strict", *map(str, dist.iterdir())],
                          capture_output=True, text=True, timeout=120)
    assert done.returncode == 0 and done.stdout.count("PASSED") == 2, done.stdout + done.stderr


def test_the_installed_wheel_runs_outside_the_checkout(venv, tmp_path):
    where = _run(venv, tmp_path, "python", "-c", "import pincal, pincal.data, pincal.robots; "
                 "print(pincal.__file__); print(pincal.data.__file__); print(pincal.shipped_data('talos.csv'))")
    assert where.returncode == 0, where.stderr
    for line in where.stdout.split():
        assert Path(line).resolve().is_relative_to(venv.resolve()) and REPO.as_posix() not in line, where.stdout
    version = _run(venv, tmp_path, "pincal", "--version")
    assert version.returncode == 0 and version.stdout.strip() == f"pincal {_version()}", version.stdout
    demo = _run(venv, tmp_path, "pincal", "demo", "--out-dir", "demo")
    assert demo.returncode == 0 and "on 200 new configs" in demo.stdout, demo.stdout + demo.stderr
    assert (tmp_path / "demo" / "ur10_calibrated.urdf").is_file()
    talos = _run(venv, tmp_path, "pincal", "data", "talos.csv").stdout.strip()
    assert Path(talos).resolve().is_relative_to(venv.resolve())
    calibrated = _run(venv, tmp_path, "pincal", "calibrate", "talos", "--data", talos, "--tool",
                      "gripper_left_base_link", "--out", "talos_cal.urdf", "--report", "talos.json",
                      "--html", "talos.html", "--model", "geometric")
    assert calibrated.returncode == 0 and "Traceback" not in calibrated.stderr, calibrated.stdout + calibrated.stderr
    assert "calibrated" in calibrated.stdout and (tmp_path / "talos.html").stat().st_size > 10_000
    assert "<img" in (tmp_path / "talos.html").read_text()


def test_pincal_data_lists_and_finds_the_shipped_sets(capsys):
    from pincal.cli import EXIT_OK, EXIT_USER_ERROR, main

    assert main(["data"]) == EXIT_OK
    listed = dict(line.split(None, 1) for line in capsys.readouterr().out.splitlines())
    shipped = {p.name for p in (REPO / "data").iterdir() if p.suffix in (".csv", ".md", ".txt", ".urdf")}
    assert set(listed) == shipped and all(Path(path).is_file() for path in listed.values())
    assert main(["data", "talos.csv"]) == EXIT_OK
    assert Path(capsys.readouterr().out.strip()).read_bytes() == (REPO / "data" / "talos.csv").read_bytes()
    assert main(["data", "fanuc.csv"]) == EXIT_USER_ERROR  # not shipped: it states no licence
    err = capsys.readouterr().err
    assert err.startswith("error: no shipped data set 'fanuc.csv'") and "talos.csv" in err and err.count("\n") == 1
    with pytest.raises(SystemExit) as stop:
        main(["--version"])
    assert stop.value.code == 0 and capsys.readouterr().out == f"pincal {_version()}\n"
