"""Packaging: LICENSE, the sdist (tests, examples) and the wheel (example problem, reference).

The packaged example problem and SCOTS reference are copies of
``examples/problems/`` and ``tests/data/reference/``; a fast test keeps them
identical. Building the sdist, then the wheel from it, is ``slow``.
"""

from __future__ import annotations

import subprocess
import sys
import tarfile
import zipfile
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[1]
DATA = ROOT / "controllers" / "abstraction" / "data"
COPIES = [
    (ROOT / "examples" / "problems" / "scots_unicycle_1x1.toml", DATA / "scots_unicycle_1x1.toml"),
    (
        ROOT / "tests" / "data" / "reference" / "scots_unicycle_1x1.npz",
        DATA / "scots_unicycle_1x1.npz",
    ),
    (ROOT / "tests" / "data" / "reference" / "README.md", DATA / "README.md"),
]


@pytest.mark.parametrize(("source", "packaged"), COPIES, ids=lambda p: p.name)
def test_packaged_copies_equal_the_repository_files(source, packaged):
    assert packaged.read_bytes() == source.read_bytes()


def test_license_is_mit_and_named_in_the_metadata():
    import tomllib

    text = (ROOT / "LICENSE").read_text(encoding="utf-8")
    assert text.startswith("MIT License")
    assert "Copyright (c) 2026 zonoenv developers" in text
    meta = tomllib.loads((ROOT / "pyproject.toml").read_text(encoding="utf-8"))
    assert meta["project"]["license"] == "MIT"


def test_no_documented_path_points_to_shared_reference():
    # a user has no shared/ folder: README and examples must name files they get
    for path in [ROOT / "README.md", *sorted((ROOT / "examples").rglob("*.*"))]:
        if path.suffix in (".md", ".py", ".toml"):
            assert "shared/reference" not in path.read_text(encoding="utf-8"), path


@pytest.mark.slow
def test_sdist_has_license_tests_examples_and_its_wheel_the_example_data(tmp_path):
    pytest.importorskip("build")
    proc = subprocess.run(
        [sys.executable, "-m", "build", "--outdir", str(tmp_path), str(ROOT)],
        capture_output=True,
        text=True,
        timeout=600,
        check=False,
    )
    assert proc.returncode == 0, proc.stdout[-3000:] + proc.stderr[-3000:]
    (sdist,) = tmp_path.glob("zonoenv-*.tar.gz")
    (wheel,) = tmp_path.glob("zonoenv-*.whl")  # built from the sdist: the sdist is complete
    with tarfile.open(sdist) as tar:
        names = {n.split("/", 1)[1] for n in tar.getnames() if "/" in n}
    for needed in (
        "LICENSE",
        "README.md",
        "tests/conftest.py",
        "tests/test_packaging.py",
        "tests/data/reference/scots_unicycle_1x1.npz",
        "tests/examples/test_examples.py",
        "examples/train_sb3.py",
        "examples/problems/scots_unicycle_1x1.toml",
    ):
        assert needed in names, needed
    assert not any(n.startswith(".venv/") or "__pycache__" in n for n in names)
    with zipfile.ZipFile(wheel) as whl:
        files = set(whl.namelist())
        meta = next(n for n in files if n.endswith(".dist-info/METADATA"))
        metadata = whl.read(meta).decode()
    for needed in (
        "controllers/abstraction/data/scots_unicycle_1x1.toml",
        "controllers/abstraction/data/scots_unicycle_1x1.npz",
        "controllers/abstraction/reference.py",
        "zonoenv/scenarios/paper.toml",
        "controllers/baselines/checkpoints/ppo_zonoenv.npz",
    ):
        assert needed in files, needed
    assert any(n.endswith(".dist-info/licenses/LICENSE") for n in files)
    assert "License-Expression: MIT" in metadata
