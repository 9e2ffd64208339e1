"""The package as a user gets it: its wheel, installed into a clean virtual environment
(no system site-packages, not the repository's ``python/`` on the path) with the oldest
release of each requirement that ``pyproject.toml`` allows, runs a client call against
the real server. The dev environment runs everything else on current releases (near the
top of the ranges); this is the bottom."""

from __future__ import annotations

import json
import os
import shutil
import subprocess
import sys
import tempfile
from pathlib import Path

import pytest
import tomllib
from packaging.requirements import Requirement
from packaging.utils import canonicalize_name
from packaging.version import Version

from tools.stubgen import PACKAGE_ROOT

from .conftest import requires_server

pytestmark = requires_server

CONSTRAINTS = PACKAGE_ROOT / "constraints.txt"

# Run by the venv's interpreter, from a temporary directory, with -I (no PYTHONPATH,
# no user site, no current directory on sys.path): opens an episode whose whole plan it
# gives, pushes frames of a red cube carried into the red bowl, streams one more.
CLIENT = r"""
import json, math, sys
from importlib.metadata import version
from pathlib import Path

import t2reward

INSIDE_BOWL = 'def satisfied(boxes):\n    c = boxes["red bowl"]\n    return shrink(c, 0.2 * c.width, 0.2 * c.height)\n'
BOWL = ("red bowl", 400.0, 300.0, 480.0, 360.0, 0.9)


def detections(step, of=10):
    x = 100.0 + (425.0 - 100.0) * step / of
    return [("red cube", x, 315.0, x + 30.0, 345.0, 0.9), BOWL]


with t2reward.Client(sys.argv[1], timeout=30.0, setup_timeout=30.0) as client:
    client.wait_for_ready(10.0)
    episode = client.open_episode(
        None,
        "Put the red cube in the red bowl",
        detections(0),
        image_size=(640, 480),
        plan={
            "objects": ["red cube", "red bowl"],
            "subgoals": [
                {"text": "The red cube is inside the red bowl.", "target": "red cube", "references": ["red bowl"]}
            ],
            "initial_status": [False],
            "affordances": [INSIDE_BOWL],
        },
        seed=7,
    )
    with episode:
        pushed = episode.push([detections(step) for step in range(1, 11)])
        stream = episode.stream()
        streamed = stream.update_for(stream.send_step([detections(10)]), timeout=10.0)
        summary = episode.close()

updates = list(pushed.updates)
print(json.dumps({
    "file": t2reward.__file__,
    "prefix": sys.prefix,
    "path": sys.path,
    "versions": {name: version(name) for name in json.loads(sys.argv[2])},
    "updates": [[u.frame_index, u.decision, u.reward, list(u.h_hat)] for u in updates],
    "streamed": [streamed.frame_index, streamed.decision, streamed.reward, list(streamed.h_hat)],
    "summary": [summary.frames, summary.decisions, summary.total_reward],
    "finite": all(math.isfinite(u.reward) for u in updates),
}))
"""


def floor_constraints() -> tuple[dict[str, str], list[str]]:
    """The lowest release each requirement of the package allows (``name==floor``),
    and for everything else (their own dependencies) the dev environment's pins, so
    that the install is the same on every run."""
    project = tomllib.loads((PACKAGE_ROOT / "pyproject.toml").read_text())["project"]
    floors = {}
    for requirement in map(Requirement, project["dependencies"]):
        lower = [spec.version for spec in requirement.specifier if spec.operator == ">="]
        assert len(lower) == 1, f"{requirement} needs one >= floor"
        floors[canonicalize_name(requirement.name)] = lower[0]
    pins = []
    for line in CONSTRAINTS.read_text().splitlines():
        line = line.strip()
        if line and not line.startswith("#") and canonicalize_name(Requirement(line).name) not in floors:
            pins.append(line)
    return floors, [f"{name}=={floor}" for name, floor in floors.items()] + pins


def run(command: list[str], *, timeout: float, **options) -> str:
    done = subprocess.run(command, capture_output=True, text=True, timeout=timeout, **options)
    assert done.returncode == 0, f"{' '.join(command)} exited with {done.returncode}:\n{done.stdout}\n{done.stderr}"
    return done.stdout


def test_the_wheel_installs_alone_and_talks_to_the_server(server_address):
    floors, constraints = floor_constraints()
    # Not pytest's tmp_path, which keeps the last runs: the venv (over 100 MB) goes with the test.
    work = Path(tempfile.mkdtemp(prefix="t2reward-wheel-"))
    try:
        # The wheel is built from a copy of the sources (an in-tree build would write
        # build/ and egg-info into python/) by the PEP 517 backend of pyproject.toml,
        # the dev environment's setuptools: what `pip wheel --no-build-isolation` runs,
        # without pip's start-up.
        source = work / "source"
        source.mkdir()
        shutil.copy2(PACKAGE_ROOT / "pyproject.toml", source)
        shutil.copytree(PACKAGE_ROOT / "t2reward", source / "t2reward", ignore=shutil.ignore_patterns("__pycache__"))
        # Nothing of this environment's Python set-up leaks in: no PYTHONPATH, no PIP_*.
        env = {k: v for k, v in os.environ.items() if k not in ("PYTHONPATH", "PYTHONHOME") and k[:4] != "PIP_"}
        backend = tomllib.loads((source / "pyproject.toml").read_text())["build-system"]["build-backend"]
        build = f"import importlib, sys; print(importlib.import_module({backend!r}).build_wheel(sys.argv[1]))"
        name = run([sys.executable, "-c", build, str(work / "dist")], timeout=120, env=env, cwd=source)
        wheel = work / "dist" / name.strip().splitlines()[-1]

        venv = work / "venv"
        run([sys.executable, "-m", "venv", "--without-pip", str(venv)], timeout=60, env=env)
        python = venv / "bin" / "python"
        pins = work / "constraints.txt"
        pins.write_text("\n".join(constraints) + "\n")
        # This pip, run by the venv's interpreter, installs into the venv; wheels come
        # from pip's cache when it has them, else from PyPI.
        # (--no-compile: byte-compiling numpy's files takes longer than the rest.)
        venv_pip = [sys.executable, "-m", "pip", "--disable-pip-version-check", "--no-input", "--python", str(python)]
        install = ["install", "-q", "--no-compile", "--only-binary=:all:", "--constraint", str(pins)]
        run([*venv_pip, *install, str(wheel)], timeout=600, env=env, cwd=work)
        run([*venv_pip, "check"], timeout=60, env=env, cwd=work)

        asked = json.dumps(["t2reward", *floors])
        out = run([str(python), "-I", "-c", CLIENT, server_address, asked], timeout=120, env=env, cwd=work)
        report = json.loads(out.strip().splitlines()[-1])

        # The package imported is the wheel's, in the venv, not python/ of the checkout.
        installed = Path(report["file"]).resolve()
        assert installed.is_relative_to(venv.resolve()), report["file"]
        assert not installed.is_relative_to(PACKAGE_ROOT.resolve())
        assert Path(report["prefix"]).resolve() == venv.resolve()
        assert all(not p or not Path(p).resolve().is_relative_to(PACKAGE_ROOT.resolve()) for p in report["path"])
    finally:
        shutil.rmtree(work, ignore_errors=True)

    for name, floor in floors.items():
        assert Version(report["versions"][name]) == Version(floor), (name, report["versions"][name], floor)

    # Ten frames pushed, the last a decision: one update, with a reward for the cube now
    # inside the bowl; then one streamed decision frame. The summary adds them up.
    updates = report["updates"]
    assert report["finite"] and len(updates) == 1, updates
    frame_index, decision, reward, h_hat = updates[0]
    assert (frame_index, decision) == (10, 1) and len(h_hat) == 1
    assert reward > 0 and h_hat[0] > 0.5, updates
    streamed_index, streamed_decision, streamed_reward, _ = report["streamed"]
    assert (streamed_index, streamed_decision) == (11, 2)
    assert report["summary"] == [11, 2, pytest.approx(reward + streamed_reward)]
