"""The synthesis memory estimate is an upper bound of the measured peak, and it honours
``ulimit -v`` (``RLIMIT_AS``) and the cgroup's limit (issue 23).

Each measurement is a fresh process (``benchmarks/synthesis_memory.py``'s child): the
peak resident set (``VmHWM``) and address space (``VmPeak``) minus what the process held
before the synthesis. Linux only (``/proc``, ``RLIMIT_AS``).
"""

from __future__ import annotations

import importlib.util
import subprocess
import sys
import tracemalloc
from pathlib import Path

import pytest

import controllers.abstraction as A
from controllers.abstraction import limits
from controllers.errors import ProblemError

ROOT = Path(__file__).resolve().parents[3]
EXAMPLE = ROOT / "controllers" / "abstraction" / "data" / "scots_unicycle_1x1.toml"
MiB = 2**20

pytestmark = pytest.mark.skipif(not sys.platform.startswith("linux"), reason="/proc, RLIMIT_AS")


def _bench():
    spec = importlib.util.spec_from_file_location(
        "synthesis_memory", ROOT / "benchmarks" / "synthesis_memory.py"
    )
    module = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(module)
    return module


# (size [m], eta_theta [rad]): 21 x 21 x 125, 61 x 61 x 125, 61 x 61 x 315 cells, 341 inputs
GRIDS = [(1.0, 0.05), (3.0, 0.05), (3.0, 0.02)]


@pytest.mark.parametrize("size, eta_theta", GRIDS, ids=["21x21x125", "61x61x125", "61x61x315"])
def test_the_estimate_bounds_the_measured_peak(size, eta_theta):
    row = _bench().measure(size, eta_theta, ROOT, timeout=300)
    estimate, rss, vm = row["estimate"], row["rss_added"], row["vm_added"]
    assert rss > 0 and vm > 0, row  # the synthesis was measured
    assert estimate >= rss and estimate >= vm, row  # an upper bound of both
    assert estimate <= 3 * max(rss, vm) + limits.PROCESS_RESERVE, row  # and not a wild one


@pytest.mark.slow
def test_the_estimate_bounds_the_peak_of_the_issue_grid():
    """168 x 168 x 629 cells (the issue's 167 x 167 x 628 grid, estimated at 539 MiB and
    measured at 2.27 GB then; 925 MiB now; 463 MiB resident and 534 MiB mapped measured with
    the solver before the compiled one)."""
    row = _bench().measure(8.35, 0.01, ROOT, timeout=1800)
    assert row["shape"] == [168, 168, 629]
    assert row["estimate"] >= max(row["rss_added"], row["vm_added"]), row


def _toml(tmp_path: Path, upper: float, eta_theta: float) -> Path:
    text = EXAMPLE.read_text()
    for old, new in (
        ("upper = [1.0, 1.0,", f"upper = [{upper}, {upper},"),
        ("eta = [0.05, 0.05, 0.05]", f"eta = [0.05, 0.05, {eta_theta}]"),
    ):
        assert old in text
        text = text.replace(old, new)
    path = tmp_path / "problem.toml"
    path.write_text(text)
    return path


def test_a_600m_limit_refuses_the_issue_grid_before_allocating(tmp_path, monkeypatch):
    """``ZONOENV_MEMORY_LIMIT=600M`` let the 167 x 167 x 628 grid through (539 MiB)."""
    problem = A.load_problem(_toml(tmp_path, 8.35, 0.01))
    assert problem.grid.shape == (168, 168, 629)
    monkeypatch.setenv("ZONOENV_MEMORY_LIMIT", "600M")
    tracemalloc.start()
    try:
        with pytest.raises(ProblemError, match=r"over the limit of 600 MiB") as info:
            A.synthesize(problem, progress=False)
        peak = tracemalloc.get_traced_memory()[1]
    finally:
        tracemalloc.stop()
    assert info.value.key == "grid.eta" and peak < 64 * MiB


# The synth CLI in a process whose address space is limited to what it maps once
# imported plus a headroom: 60 MiB, under the estimate of the 61 x 61 x 315 synthesis
# (refused before it starts); 5 MiB with the estimate switched off, so that the first
# large array fails with numpy's MemoryError (with 15-30 MiB the solver's numba loading
# fails first, with a SystemError, which the estimate's reserve is there to prevent).
HEADROOM = {"seen": 60, "blind": 5}  # [MiB]
CHILD = (
    "import resource, sys\n"
    "from zonoenv.cli import main\n"
    "import controllers.abstraction.problem as P, controllers.abstraction.store\n"
    "import controllers.abstraction.synth_cli\n"
    "if sys.argv[1] == 'blind':  # an estimate that misses: the last line of defence\n"
    "    P.synthesis_bytes = lambda shape, n: 1\n"
    "vm = int(open('/proc/self/status').read().split('VmSize:')[1].split()[0]) * 1024\n"
    "resource.setrlimit(resource.RLIMIT_AS, (vm + int(sys.argv[2]) * 2**20, -1))\n"
    "sys.exit(main(sys.argv[3:]))\n"
)


def _limited_synth(tmp_path: Path, mode: str) -> subprocess.CompletedProcess:
    path = _toml(tmp_path, 3.0, 0.02)
    args = ["synth", str(path), "--out", str(tmp_path / "c.zctl"), "--quiet"]
    return subprocess.run(
        [sys.executable, "-c", CHILD, mode, str(HEADROOM[mode]), *args],
        capture_output=True,
        text=True,
        cwd=ROOT,
        timeout=300,
    )


def test_synth_under_a_tight_address_space_limit_is_refused_in_one_line(tmp_path):
    run = _limited_synth(tmp_path, "seen")
    assert run.returncode == 2, run.stderr[-2000:]
    assert run.stderr.count("\n") == 1 and "Traceback" not in run.stderr
    assert "MemoryError" not in run.stderr
    assert "grid.eta" in run.stderr and "ulimit -v (RLIMIT_AS)" in run.stderr
    assert "would need about" in run.stderr and "61 x 61 x 315 cells" in run.stderr
    assert not (tmp_path / "c.zctl").exists()


def test_an_out_of_memory_synthesis_ends_in_one_line_and_exit_2(tmp_path):
    """Were the estimate wrong, numpy's MemoryError is still the one-line error."""
    run = _limited_synth(tmp_path, "blind")
    assert run.returncode == 2, run.stderr[-2000:]
    assert run.stderr.count("\n") == 1 and "Traceback" not in run.stderr
    assert "out of memory during the synthesis" in run.stderr and "RLIMIT_AS" in run.stderr
    assert not (tmp_path / "c.zctl").exists()


def test_the_address_space_left_bounds_the_limit():
    code = (
        "import resource\n"
        "from controllers.abstraction import limits\n"
        "vm = int(open('/proc/self/status').read().split('VmSize:')[1].split()[0]) * 1024\n"
        "resource.setrlimit(resource.RLIMIT_AS, (vm + 300 * 2**20, -1))\n"
        "cap, why = limits.limit_and_reason()\n"
        "print(cap // 2**20, why)\n"
    )
    run = subprocess.run(
        [sys.executable, "-c", code], capture_output=True, text=True, cwd=ROOT, timeout=120
    )
    assert run.returncode == 0, run.stderr
    mib, why = run.stdout.split(" ", 1)
    assert 250 <= int(mib) <= 300 and "RLIMIT_AS" in why


def _write(path: Path, text: str) -> None:
    path.parent.mkdir(parents=True, exist_ok=True)
    path.write_text(text)


def test_cgroup_v2_limit_is_the_tightest_group_above(tmp_path):
    root = tmp_path / "cg"
    _write(root / "memory.max", "max\n")  # the root: no limit
    _write(root / "a" / "memory.max", str(1000 * MiB))
    _write(root / "a" / "memory.current", str(400 * MiB))
    _write(root / "a" / "b" / "memory.max", "max\n")
    _write(root / "a" / "b" / "memory.current", str(300 * MiB))
    _write(tmp_path / "cgroup", "0::/a/b\n")
    left = limits.cgroup_memory_left(str(root), str(tmp_path / "cgroup"))
    assert left == 600 * MiB
    _write(root / "a" / "b" / "memory.max", str(350 * MiB))
    assert limits.cgroup_memory_left(str(root), str(tmp_path / "cgroup")) == 50 * MiB


def test_cgroup_v1_limit_and_no_limit(tmp_path):
    root = tmp_path / "cg"
    _write(root / "memory" / "x" / "memory.limit_in_bytes", str(2000 * MiB))
    _write(root / "memory" / "x" / "memory.usage_in_bytes", str(500 * MiB))
    _write(root / "memory" / "memory.limit_in_bytes", str(2**63 - 4096))  # "no limit"
    _write(tmp_path / "cgroup", "12:cpu:/x\n4:memory:/x\n")
    assert limits.cgroup_memory_left(str(root), str(tmp_path / "cgroup")) == 1500 * MiB
    _write(tmp_path / "cgroup", "12:cpu:/x\n")  # no memory controller
    assert limits.cgroup_memory_left(str(root), str(tmp_path / "cgroup")) is None
    assert limits.cgroup_memory_left(str(root), str(tmp_path / "missing")) is None


def test_the_cgroup_left_bounds_the_limit(monkeypatch):
    monkeypatch.delenv("ZONOENV_MEMORY_LIMIT", raising=False)
    monkeypatch.setattr(limits, "cgroup_memory_left", lambda: 123 * MiB)
    monkeypatch.setattr(limits, "address_space_left", lambda: None)
    cap, why = limits.limit_and_reason()
    assert cap == 123 * MiB and "cgroup" in why
    with pytest.raises(ProblemError, match=r"limit of 123 MiB \(the memory left in the"):
        A.synthesize(A.load_problem(EXAMPLE), progress=False)
