"""A pytest plugin for every suite of the repository (python/tests, tests/), loaded by
``scripts/test`` with ``-p tools.pytest_plugin``. Not a root conftest.py: pytest takes
python/pyproject.toml as its configuration file, so its rootdir is python/ and a
conftest.py above it is never loaded.

Tests that need a built binary or an installed tool skip, saying what is missing, so
that a developer can run a part of the suites. ``scripts/test`` sets
``T2REWARD_FORBID_SKIPS=1``: there every check must run, and a skipped test fails the
run."""

from __future__ import annotations

import os
import shutil
import tempfile

import pytest

_skipped: list[str] = []

_torch_cache: str | None = None


def pytest_configure(config: pytest.Config) -> None:
    # Torch makes its compile cache directory, /tmp/torchinductor_<user>, when a model
    # first runs, unless TORCHINDUCTOR_CACHE_DIR says otherwise. Set before collection,
    # so that every process the tests start inherits it; removed when the run ends.
    global _torch_cache
    if "TORCHINDUCTOR_CACHE_DIR" not in os.environ:
        _torch_cache = tempfile.mkdtemp(prefix="t2reward-torch-cache-")
        os.environ["TORCHINDUCTOR_CACHE_DIR"] = _torch_cache


def pytest_unconfigure(config: pytest.Config) -> None:
    if _torch_cache is not None:
        shutil.rmtree(_torch_cache, ignore_errors=True)


def pytest_runtest_logreport(report: pytest.TestReport) -> None:
    if report.skipped:
        _skipped.append(report.nodeid)


def pytest_sessionfinish(session: pytest.Session, exitstatus: int) -> None:
    if _skipped and os.environ.get("T2REWARD_FORBID_SKIPS") == "1":
        print(f"\n{len(_skipped)} test(s) skipped with T2REWARD_FORBID_SKIPS=1:", *_skipped, sep="\n  ")
        session.exitstatus = pytest.ExitCode.TESTS_FAILED
