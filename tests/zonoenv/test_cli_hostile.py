"""The CLI under hostile input: names from files never choose where files go, bad files
and missing extras end in one line and exit status 2, before any work."""

from __future__ import annotations

import argparse
import os
import subprocess
import sys
import time
from pathlib import Path

import pytest
from hypothesis import given
from hypothesis import strategies as st

from zonoenv import cli
from zonoenv.files import output_path, safe_stem
from zonoenv.scenario import dumps, load

ROOT = Path(__file__).resolve().parents[2]


def _files(root: Path) -> set[Path]:
    return {p for p in root.rglob("*") if p.is_file()}


def _hostile_names(tmp_path: Path) -> list[str]:
    return [
        str(tmp_path / "outside" / "evil"),  # absolute
        "../../escape",
        "../x",
        "a\0b",
        "nested/dir/name",
        "..",
        "\x1b[31mred",
    ]


def _scenario_file(tmp_path: Path, name: str, k: int) -> Path:
    text = dumps(load("crossing").replace(name=name))
    path = tmp_path / "in" / f"s{k}.toml"
    path.parent.mkdir(exist_ok=True)
    path.write_text(text, encoding="utf-8")
    return path


@given(st.text(max_size=300))
def test_safe_stem_never_leaves_its_folder(text):
    stem = safe_stem(text)
    assert stem and len(stem) <= 100
    assert "/" not in stem and "\\" not in stem and ".." not in stem
    assert not stem.startswith(".")
    assert all(ch.isascii() and ch.isprintable() for ch in stem)
    assert output_path("out", text, ".png").parent == Path("out")


@pytest.mark.parametrize("with_out", [False, True])
def test_show_writes_only_inside_its_output_folder(tmp_path, monkeypatch, capsys, with_out):
    work = tmp_path / "work"
    work.mkdir()
    monkeypatch.chdir(work)
    out_dir = tmp_path / "chosen"
    paths = [_scenario_file(tmp_path, n, k) for k, n in enumerate(_hostile_names(tmp_path))]
    before = _files(tmp_path)
    for path in paths:
        args = ["show", str(path), "--dpi", "30"] + (["--out", str(out_dir)] if with_out else [])
        assert cli.main(args) == 0
    written = _files(tmp_path) - before
    folder = out_dir if with_out else work / "out"
    assert len(written) == len(paths)  # one PNG each: none overwrote another, none escaped
    assert all(p.parent == folder and p.suffix == ".png" for p in written), written
    assert not (tmp_path / "outside").exists()
    printed = capsys.readouterr().out.split()
    assert {Path(p).resolve() for p in printed} == {p.resolve() for p in written}


def test_show_honours_an_explicit_file(tmp_path, monkeypatch):
    monkeypatch.chdir(tmp_path)
    path = _scenario_file(tmp_path, "/etc/evil", 0)
    assert cli.main(["show", str(path), "--out", "map.png"]) == 0
    assert (tmp_path / "map.png").is_file()


@pytest.mark.slow
def test_demo_writes_only_inside_out(tmp_path, monkeypatch):
    """``demo --out`` is honoured whatever the scenario's name (a 3 x 2 m map, one robot)."""
    text = "\n".join(
        [
            f'name = "{tmp_path / "outside" / "evil"}/../../x"',
            "tau = 0.3",
            "max_time = 3.0",
            "sensing_radius = 1.0",
            "[workspace]",
            "bounds = [[0.0, 3.0], [0.0, 2.0]]",
            "[[robots]]",
            "start = [0.5, 1.0, 0.0]",
            "goal = { box = [2.2, 2.8, 0.7, 1.3] }",
            "[abstraction]",
            "eps = 0.2",
            "state_eta = [0.1, 0.1, 0.2]",
            "input_eta = [0.25, 0.5]",
            "horizon = 3",
            "zonotopes = 4",  # 8 cells of this map leave no route at eps 0.2 (refused at reset)
        ]
    )
    scenario = tmp_path / "tiny.toml"
    scenario.write_text(text)
    work, out_dir = tmp_path / "work", tmp_path / "demo_out"
    work.mkdir()
    monkeypatch.chdir(work)
    monkeypatch.setenv("ZONOENV_CACHE", str(tmp_path / "cache"))
    before = _files(tmp_path)
    cli.main(["demo", "--scenario", str(scenario), "--out", str(out_dir), "--quiet", "--gif"])
    written = {p for p in _files(tmp_path) - before if (tmp_path / "cache") not in p.parents}
    assert {p.parent for p in written} == {out_dir}
    assert {p.suffix for p in written} == {".png", ".gif"}
    assert not (tmp_path / "outside").exists()


@pytest.mark.parametrize("command", ["show", "demo"])
def test_bad_scenario_files_end_in_one_line(tmp_path, capsys, command):
    fifo = tmp_path / "pipe.toml"
    os.mkfifo(fifo)
    args = ["show", str(fifo)] if command == "show" else ["demo", "--scenario", str(fifo)]
    t0 = time.perf_counter()
    assert cli.main([*args, "--out", str(tmp_path / "o")]) == 2
    assert time.perf_counter() - t0 < 10.0
    captured = capsys.readouterr()
    message = (captured.out + captured.err).strip()
    assert len(message.splitlines()) == 1 and "not a regular file" in message
    assert not (tmp_path / "o").exists()


_BLOCK = """
import sys, importlib.abc

class Block(importlib.abc.MetaPathFinder):
    def find_spec(self, name, path=None, target=None):
        if name.split(".")[0] == "matplotlib":
            raise ModuleNotFoundError(f"No module named {name!r}", name=name)
        return None

sys.meta_path.insert(0, Block())
from zonoenv.cli import main
sys.exit(main(sys.argv[1:]))
"""


@pytest.mark.parametrize(
    "args",
    [
        ["demo", "--out", "demo_out"],
        ["show", "paper"],
        ["bench", "--scenarios", "crossing", "--policies", "zero", "--out", "bench_out"],
    ],
    ids=["demo", "show", "bench"],
)
def test_missing_extra_is_one_line_and_exit_2_before_any_work(tmp_path, args):
    env = {**os.environ, "ZONOENV_CACHE": str(tmp_path / "cache")}
    env["PYTHONPATH"] = os.pathsep.join(filter(None, [str(ROOT), env.get("PYTHONPATH")]))
    t0 = time.perf_counter()
    out = subprocess.run(
        [sys.executable, "-c", _BLOCK, *args],
        cwd=tmp_path,
        env=env,
        capture_output=True,
        text=True,
        timeout=120,
    )
    wall = time.perf_counter() - t0
    assert out.returncode == 2, out.stderr
    lines = out.stderr.strip().splitlines()
    assert len(lines) == 1, out.stderr
    assert "matplotlib" in lines[0] and "pip install 'zonoenv[render]'" in lines[0]
    assert "Traceback" not in out.stderr and not out.stdout.strip()
    assert list(tmp_path.iterdir()) == []  # no output, no cache: no work was done
    assert wall < 60.0  # the demo's synthesis alone takes longer than its imports


def test_bench_without_plots_needs_no_matplotlib():
    assert cli.missing_extra("bench", argparse.Namespace(no_plots=True)) is None
    assert cli.missing_extra("scenarios", argparse.Namespace()) is None


@pytest.mark.parametrize(
    ("old", "new", "field"),
    [("tau = 0.3", "tau = 5e-324", "tau"), ("max_time = 120.0", "max_time = 1e308", "max_time")],
)
def test_bench_on_an_absurd_file_is_one_typed_line(tmp_path, capsys, old, new, field):
    text = dumps(load("paper"))
    assert old in text
    path = tmp_path / "absurd.toml"
    path.write_text(text.replace(old, new, 1))
    out = tmp_path / "bench_out"
    args = ["bench", "--scenarios", str(path), "--policies", "zero", "--episodes", "1"]
    assert cli.main([*args, "--out", str(out), "--quiet", "--no-plots"]) == 2
    err = capsys.readouterr().err.strip()
    assert len(err.splitlines()) == 1 and f"{field}:" in err and "Traceback" not in err


def test_closed_pipe_is_not_a_traceback():
    """`zonoenv scenarios | head -1`: the reader leaves before the command writes (closed
    here before the child has even imported); the command ends quietly, status 0."""
    proc = subprocess.Popen(
        [sys.executable, "-m", "zonoenv.cli", "scenarios"],
        stdout=subprocess.PIPE,
        stderr=subprocess.PIPE,
        cwd=ROOT,
    )
    proc.stdout.close()
    err = proc.stderr.read().decode()
    assert proc.wait(timeout=60) == 0
    assert "Traceback" not in err and "BrokenPipeError" not in err
