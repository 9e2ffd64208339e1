"""Generates the gRPC stubs in ``python/t2reward/v1`` from the repository's ``proto/``
tree.

The stubs are checked in so that installing the package needs no protoc; a test
regenerates them into a temporary directory and fails when they differ. Run from the
repository root:

    python -m tools.stubgen            # rewrite python/t2reward/v1/*_pb2*.py[i]
    python -m tools.stubgen --check    # exit 1 when they are stale
"""

from __future__ import annotations

import argparse
import filecmp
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


def proto_files(proto_root: Path = PROTO_ROOT) -> list[Path]:
    """The t2reward protos, relative to ``proto_root``, in a stable order."""
    return sorted(p.relative_to(proto_root) for p in (proto_root / "t2reward").rglob("*.proto"))


def generate(out_root: Path, proto_root: Path = PROTO_ROOT) -> list[Path]:
    """Runs protoc (from grpcio-tools) into ``out_root``; returns the files written,
    relative to ``out_root``."""
    # grpc_tools is a development dependency: imported here so the package itself
    # does not need it.
    import grpc_tools
    from grpc_tools import protoc

    protos = proto_files(proto_root)
    if not protos:
        raise FileNotFoundError(f"no .proto files under {proto_root / 't2reward'}")
    well_known = Path(grpc_tools.__file__).parent / "_proto"
    out_root.mkdir(parents=True, exist_ok=True)
    args = [
        "grpc_tools.protoc",
        f"-I{proto_root}",
        f"-I{well_known}",
        f"--python_out={out_root}",
        f"--pyi_out={out_root}",
        f"--grpc_python_out={out_root}",
        *(str(p) for p in protos),
    ]
    status = protoc.main(args)
    if status != 0:
        raise RuntimeError(f"protoc failed with status {status}")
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
    parser.add_argument("--check", action="store_true", help="only report stale stubs, exit 1 if any")
    args = parser.parse_args(argv)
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
