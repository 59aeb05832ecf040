"""The compiled cascade is an optional build: without a C compiler the package installs and the Python one answers."""

import os
import shutil
import subprocess
import sys
import zipfile
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parent.parent


@pytest.mark.slow
def test_a_wheel_built_without_a_c_compiler_works_and_says_so(tmp_path):
    source = tmp_path / "src"
    source.mkdir()
    for part in ("pyproject.toml", "setup.py", "README.md"):
        shutil.copy(ROOT / part, source / part)
    ignore = shutil.ignore_patterns("*.so", "__pycache__", "build")
    for folder in ("hqp", "robots"):
        shutil.copytree(ROOT / folder, source / folder, ignore=ignore)
    env = {**_environ(), "CC": "/bin/false"}  # every compile fails: the extension is skipped, not the install
    built = subprocess.run(
        [sys.executable, "-m", "pip", "wheel", str(source), "--no-deps", "-q", "-w", str(tmp_path / "wheel")],
        capture_output=True,
        text=True,
        env=env,
        timeout=600,
    )
    assert built.returncode == 0, built.stderr[-2000:]
    (wheel,) = (tmp_path / "wheel").glob("*.whl")
    with zipfile.ZipFile(wheel) as z:
        names = z.namelist()
        assert not any(name.endswith(".so") for name in names)  # no extension in it
        assert not any("_native" in name for name in names)  # and no C sources installed
        z.extractall(tmp_path / "site")
    code = (
        "import numpy as np, hqp, hqp.methods.compiled_cascade as c\n"
        "from hqp.bench.overhead import paper_levels, BOUND\n"
        "print(c.STATUS)\n"
        "print(hqp.solve(paper_levels(), lb=np.full(2, -BOUND), ub=np.full(2, BOUND)).cascade)\n"
    )
    run = subprocess.run(
        [sys.executable, "-c", code],
        capture_output=True,
        text=True,
        env={**_environ(), "PYTHONPATH": str(tmp_path / "site")},
        cwd=tmp_path,
        timeout=120,
    )
    assert run.returncode == 0, run.stderr
    status, cascade = run.stdout.strip().splitlines()
    assert status.startswith("not built (")
    assert status.endswith("the Python small cascade answers")
    assert cascade == "small"


def _environ() -> dict:
    return dict(os.environ)
