"""Generates the gRPC stubs in ``python/t2reward/v1`` from the repository's ``proto/``
tree, with a pinned generator.

The stubs are checked in so that installing the package needs no protoc; a test
regenerates them into a temporary directory and fails when they differ. Run from the
repository root:

    python -m tools.stubgen                      # rewrite python/t2reward/v1/*_pb2*.py[i]
    python -m tools.stubgen --check              # exit 1 when they are stale
    python -m tools.stubgen --install-generator  # fetch the pinned generator only

The generator is grpcio-tools ``GENERATOR_VERSION``, whatever grpcio-tools or protobuf
the running environment has: the version of protoc decides which protobuf runtimes
the stubs load on. Its protoc (libprotoc 25) writes the gencode of protobuf
``GENCODE_VERSION`` without the runtime version check that protoc 27 and later put
in every ``*_pb2.py`` (newer gencode refuses any runtime older than itself), and its
gRPC plugin writes no ``GRPC_GENERATED_VERSION`` check. The stubs so load on every
protobuf runtime of ``PROTOBUF_RANGE``, the range ``python/pyproject.toml`` asks for
(tried on 4.21.6, 4.25.9, 5.26.1, 5.29.6, 6.30.0, 6.31.1, 6.33.6, 7.34.0, 7.35.1 and
7.37.0, with warnings as errors).

It is installed with pip (``--no-deps``: it needs no protobuf to run protoc) into a
directory of its own, ``generator_dir()``, not into the environment, since its own
requirement ``protobuf<5`` would clash with the runtime the environment tests against.
Its wheels are for CPython 3.8 to 3.12; set ``T2REWARD_STUBGEN_PYTHON`` to such an
interpreter when the current one is newer.
"""

from __future__ import annotations

import argparse
import filecmp
import os
import shutil
import subprocess
import sys
import tempfile
from pathlib import Path

REPO = Path(__file__).resolve().parents[1]
"""The source checkout."""

PACKAGE_ROOT = REPO / "python"
"""The directory holding the ``t2reward`` package."""

PROTO_ROOT = REPO / "proto"
"""The repository's proto include root."""

GENERATED_SUFFIXES = ("_pb2.py", "_pb2.pyi", "_pb2_grpc.py")

GENERATOR_VERSION = "1.62.3"
"""The grpcio-tools release whose protoc and gRPC plugin write the stubs."""

GENCODE_VERSION = "4.25.1"
"""The protobuf gencode version that ``GENERATOR_VERSION``'s protoc writes (in the
``# Protobuf Python Version:`` line of each ``*_pb2.py``)."""

PROTOBUF_RANGE = ">=4.21.6,<8"
"""The protobuf runtimes the stubs load on: from grpcio-tools 1.62's own floor (it
loads the code its protoc writes on protobuf 4.21.6 and later) up to the last major
tried. A protobuf 8 must be tried before the range may grow."""

GRPCIO_RANGE = ">=1.62.3,<2"
"""The grpcio runtimes of the package: the stubs check no grpcio version; the floor is
the generator's own (grpcio-tools 1.62.3 asks for grpcio>=1.62.3), the lowest the
wheel-install test runs the client on."""

GENERATOR_PYTHON_VARIABLE = "T2REWARD_STUBGEN_PYTHON"
GENERATOR_DIR_VARIABLE = "T2REWARD_STUBGEN_DIR"

# Run by the generator's interpreter: put the pinned grpc_tools first on the path (an
# environment may have another grpcio-tools installed), make sure it is that one, run
# protoc with the arguments given.
_RUN_PROTOC = """
import sys
from pathlib import Path
generator = Path(sys.argv[1]).resolve()
sys.path.insert(0, str(generator))
import grpc_tools
from grpc_tools import protoc
if generator not in Path(grpc_tools.__file__).resolve().parents:
    sys.exit(f"grpc_tools came from {grpc_tools.__file__}, not {generator}")
args = [arg.replace("@WELL_KNOWN@", str(Path(grpc_tools.__file__).parent / "_proto")) for arg in sys.argv[2:]]
sys.exit(protoc.main(["grpc_tools.protoc", *args]))
"""


def generator_python() -> str:
    """The interpreter that runs the generator: ``$T2REWARD_STUBGEN_PYTHON``, else
    this one."""
    return os.environ.get(GENERATOR_PYTHON_VARIABLE) or sys.executable


def generator_dir(python: str | None = None) -> Path:
    """Where the pinned grpcio-tools lives: ``$T2REWARD_STUBGEN_DIR`` when set; else
    inside the virtual environment that runs this (``<venv>/stubgen/...``, removed with
    it); else under ``~/.cache/t2reward/stubgen``. One directory per interpreter
    version, as the generator is a compiled extension."""
    given = os.environ.get(GENERATOR_DIR_VARIABLE)
    if given:
        return Path(given)
    python = python or generator_python()
    if python == sys.executable:
        tag = sys.implementation.cache_tag
    else:
        tag = subprocess.run(
            [python, "-I", "-c", "import sys; print(sys.implementation.cache_tag)"],
            capture_output=True,
            text=True,
            check=True,
        ).stdout.strip()
    name = f"grpcio-tools-{GENERATOR_VERSION}-{tag}"
    if python == sys.executable and sys.prefix != sys.base_prefix:
        return Path(sys.prefix) / "stubgen" / name
    cache = Path(os.environ.get("XDG_CACHE_HOME") or Path.home() / ".cache")
    return cache / "t2reward" / "stubgen" / name


def _installed(directory: Path) -> bool:
    return (directory / "grpc_tools" / "protoc.py").is_file() and (
        directory / f"grpcio_tools-{GENERATOR_VERSION}.dist-info"
    ).is_dir()


def install_generator(directory: Path | None = None) -> Path:
    """Installs grpcio-tools ``GENERATOR_VERSION`` (a wheel, without its dependencies)
    into ``directory`` (default ``generator_dir()``) unless it is there; returns the
    directory. pip takes the wheel from its cache when it has it, else from PyPI."""
    python = generator_python()
    directory = directory or generator_dir(python)
    if _installed(directory):
        return directory
    directory.parent.mkdir(parents=True, exist_ok=True)
    # Into a sibling first and renamed, so that a concurrent run never sees half of it.
    staging = Path(tempfile.mkdtemp(prefix=f".{directory.name}-", dir=directory.parent))
    try:
        subprocess.run(
            [
                python,
                "-m",
                "pip",
                "install",
                "--quiet",
                "--disable-pip-version-check",
                "--no-deps",
                "--only-binary=:all:",
                "--target",
                str(staging),
                f"grpcio-tools=={GENERATOR_VERSION}",
            ],
            check=True,
        )
        if directory.exists() and not _installed(directory):
            shutil.rmtree(directory)  # what an interrupted run left
        try:
            staging.rename(directory)
        except OSError:
            # Another run installed it meanwhile.
            if not _installed(directory):
                raise
    finally:
        shutil.rmtree(staging, ignore_errors=True)
    return directory


def proto_files(proto_root: Path = PROTO_ROOT) -> list[Path]:
    """The t2reward protos, relative to ``proto_root``, in a stable order."""
    return sorted(p.relative_to(proto_root) for p in (proto_root / "t2reward").rglob("*.proto"))


def generate(out_root: Path, proto_root: Path = PROTO_ROOT) -> list[Path]:
    """Runs the pinned protoc (installing it first if needed) into ``out_root``;
    returns the files written, relative to ``out_root``."""
    protos = proto_files(proto_root)
    if not protos:
        raise FileNotFoundError(f"no .proto files under {proto_root / 't2reward'}")
    generator = install_generator()
    out_root.mkdir(parents=True, exist_ok=True)
    args = [
        f"-I{proto_root}",
        "-I@WELL_KNOWN@",
        f"--python_out={out_root}",
        f"--pyi_out={out_root}",
        f"--grpc_python_out={out_root}",
        *(str(p) for p in protos),
    ]
    run = subprocess.run(
        [generator_python(), "-I", "-c", _RUN_PROTOC, str(generator), *args], capture_output=True, text=True
    )
    if run.returncode != 0:
        raise RuntimeError(f"protoc failed with status {run.returncode}: {run.stderr.strip()}")
    return sorted(
        p.relative_to(out_root) for p in out_root.rglob("*") if p.is_file() and p.name.endswith(GENERATED_SUFFIXES)
    )


def checked_in(package_root: Path = PACKAGE_ROOT) -> list[Path]:
    """Generated files present in the source tree, relative to ``package_root``."""
    return sorted(
        p.relative_to(package_root)
        for p in (package_root / "t2reward").rglob("*")
        if p.is_file() and p.name.endswith(GENERATED_SUFFIXES)
    )


def stale_files(package_root: Path = PACKAGE_ROOT, proto_root: Path = PROTO_ROOT) -> list[str]:
    """Describes every difference between the checked-in stubs and fresh ones;
    empty when they are up to date."""
    with tempfile.TemporaryDirectory() as tmp:
        fresh_root = Path(tmp)
        fresh = generate(fresh_root, proto_root)
        present = checked_in(package_root)
        problems = [f"missing: {p}" for p in fresh if p not in present]
        problems += [f"no longer generated: {p}" for p in present if p not in fresh]
        problems += [
            f"differs: {p}"
            for p in fresh
            if p in present and not filecmp.cmp(fresh_root / p, package_root / p, shallow=False)
        ]
        return problems


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(prog="python -m tools.stubgen", description=__doc__.splitlines()[0])
    action = parser.add_mutually_exclusive_group()
    action.add_argument("--check", action="store_true", help="only report stale stubs, exit 1 if any")
    action.add_argument(
        "--install-generator", action="store_true", help=f"only install grpcio-tools {GENERATOR_VERSION}"
    )
    args = parser.parse_args(argv)
    if args.install_generator:
        print(install_generator())
        return 0
    if args.check:
        problems = stale_files()
        for problem in problems:
            print(problem, file=sys.stderr)
        return 1 if problems else 0
    # Stubs of a proto that no longer exists must not linger.
    for old in checked_in():
        (PACKAGE_ROOT / old).unlink()
    for written in generate(PACKAGE_ROOT):
        print(written)
    return 0


if __name__ == "__main__":
    sys.exit(main())
