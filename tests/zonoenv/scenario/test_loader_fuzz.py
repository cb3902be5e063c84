"""Fuzzing the loader: every mutation of a shipped file, and hostile generated files, load
or raise ScenarioError naming a field, within a per-case budget of counted work.

The budget per case is a count: each case is loaded under ``max_validation_work =
CASE_WORK`` vertices, and the work the validator counted
(``zonoenv.scenario.validate.last_work``) must stay within it; a case whose
reachability check would need more is refused (a ScenarioError), not computed.
The CPU-time bound and the wall deadline are generous guards only (the machine is shared).
"""

from __future__ import annotations

import math
import time
from datetime import timedelta
from pathlib import Path

import pytest
from hypothesis import HealthCheck, event, given, settings
from hypothesis import strategies as st

import zonoenv.scenario.validate as validate_module
from zonoenv import limits
from zonoenv.errors import ScenarioError
from zonoenv.scenario import dumps, load, loads
from zonoenv.scenario.validate import last_work

SHIPPED = {name: dumps(load(name)) for name in ("paper", "crossing", "corridor_swap", "depot")}
HOSTILE_NUMBERS = [
    "0", "-0.0", "1e-324", "5e-324", "1e-14", "1e308", "-1e308", "1e300", "nan", "inf",
    "-inf", "1e999", "123456789", "-1", "0.0000001", "true", '"x"', "[]", "{}",
]  # fmt: skip
CASE_WORK = 200_000  # [vertices] the per-case budget (a count; the default limit is 1e6)
GUARD_S = 30.0  # [s] CPU per case: a test-side guard, not the bound being tested
WALL = timedelta(seconds=120)  # hypothesis's per-case wall deadline: a guard only


def _check(text: str) -> None:
    """Load ``text`` under the per-case budget: a Scenario or a ScenarioError, nothing else."""
    validate_module._LAST_WORK = None  # (the count of this case only)
    t0 = time.process_time()
    with limits.override(max_validation_work=CASE_WORK):
        try:
            loads(text)
            event("loaded")
        except ScenarioError as err:
            assert err.field, err  # a clear error names the field
            event("over the work budget" if "max_validation_work" in str(err) else "refused")
    work = last_work()
    assert work is None or work <= CASE_WORK
    assert time.process_time() - t0 < GUARD_S


@st.composite
def mutated(draw):
    """A shipped file with some numbers replaced, lines dropped or repeated, or bytes flipped."""
    text = SHIPPED[draw(st.sampled_from(sorted(SHIPPED)))]
    lines = text.splitlines()
    for _ in range(draw(st.integers(1, 4))):
        k = draw(st.integers(0, len(lines) - 1))
        action = draw(st.sampled_from(["number", "drop", "repeat", "flip"]))
        if action == "number" and "=" in lines[k]:
            key = lines[k].split("=")[0]
            lines[k] = f"{key}= {draw(st.sampled_from(HOSTILE_NUMBERS))}"
        elif action == "drop":
            del lines[k]
            if not lines:
                lines = ["x = 1"]
        elif action == "repeat":
            lines[k:k] = [lines[k]] * draw(st.integers(1, 50))
        else:
            line = lines[k]
            if line:
                at = draw(st.integers(0, len(line) - 1))
                lines[k] = line[:at] + draw(st.characters(max_codepoint=0x7F)) + line[at + 1 :]
    return "\n".join(lines) + "\n"


@st.composite
def hostile(draw):
    """A valid-looking file built to be expensive: many radii, jagged polygons, a wall.

    Jagged stars fill the upper half; the robots stand in a row at the bottom, each with
    its own radius; goals lie anywhere (some in a star, some behind the wall, some tiny),
    so that cases reach the reachability check, and some fail it."""
    side = draw(st.floats(8.0, 60.0))
    head = 'name = "fuzz"\ntau = 0.3\nmax_time = 60.0\nsensing_radius = 1.0\n'
    parts = [head, f"[workspace]\nbounds = [[0.0, {side}], [0.0, {side}]]\n"]
    mid = side / 2
    for _ in range(draw(st.integers(0, 30))):
        cx, cy = draw(st.floats(1.0, side - 1.0)), draw(st.floats(mid + 1.0, side - 1.0))
        room = min(cx, side - cx, cy - mid, side - cy) * 0.95
        n = draw(st.integers(3, 3000))
        r1, r2 = draw(st.floats(0.05, room)), draw(st.floats(0.01, room))
        pts = ", ".join(
            f"[{cx + (r1 if k % 2 else r2) * math.cos(2 * math.pi * k / n):.5f}, "
            f"{cy + (r1 if k % 2 else r2) * math.sin(2 * math.pi * k / n):.5f}]"
            for k in range(n)
        )
        parts.append(f"[[obstacles]]\npolygon = [{pts}]\n")
    if draw(st.booleans()):  # a wall across the middle, with or without a gap
        gap = draw(st.sampled_from([0.0, 0.3, 2.0]))
        parts.append(f"[[obstacles]]\nbox = [0.0, {side / 2 - gap / 2}, {mid - 0.2}, {mid}]\n")
        parts.append(f"[[obstacles]]\nbox = [{side / 2 + gap / 2}, {side}, {mid - 0.2}, {mid}]\n")
    n = draw(st.integers(1, min(60, int(side / 1.1) - 1)))
    flaw = draw(st.sampled_from(["none"] * 4 + ["tiny goal", "late start"]))
    for k in range(n):
        r = draw(st.floats(0.01, 0.5))
        high = draw(st.integers(0, 9)) == 0  # a goal among the stars, or behind the wall
        gy = draw(st.floats(mid + 0.1, side - 0.5) if high else st.floats(1.2, mid - 0.8))
        gx = draw(st.floats(0.0, side - 0.5))
        g = 1e-9 if flaw == "tiny goal" and k == n - 1 else draw(st.sampled_from([0.3, 0.5]))
        start_time = "1e9" if flaw == "late start" and k == n - 1 else "0.0"
        parts.append(
            f"[[robots]]\nstart = [{0.6 + 1.1 * k}, 0.6, 0.0]\nradius = {r}\n"
            f"goal = {{ box = [{gx}, {gx + g}, {gy}, {gy + g}] }}\nstart_time = {start_time}\n"
        )
    return "\n".join(parts)


@settings(max_examples=120, deadline=WALL, suppress_health_check=[HealthCheck.too_slow])
@given(mutated())
def test_mutated_shipped_files_load_or_raise_scenario_error(text):
    _check(text)


@settings(max_examples=8, deadline=WALL, suppress_health_check=[HealthCheck.too_slow])
@given(hostile())
def test_hostile_generated_files_stay_within_the_work_budget(text):
    _check(text)


@pytest.mark.slow
@settings(
    max_examples=100,
    deadline=WALL,
    suppress_health_check=[HealthCheck.too_slow],
    derandomize=True,  # one fixed sequence, so that CI is reproducible
)
@given(hostile())
def test_many_hostile_generated_files_stay_within_the_work_budget(text):
    _check(text)


COMB = Path(__file__).parents[2] / "data" / "scenarios" / "hostile_comb_obstacles.toml"


@pytest.mark.parametrize("limit", [CASE_WORK, limits.Limits().max_validation_work])
def test_comb_obstacles_are_refused_as_over_the_work_budget(limit):
    """Thin concave spikes that all meet (758 to 2,135 vertices, valid and simple): their
    buffers cost about the square of the vertices, and the count says so before they are
    computed. Found by the random run of the test above in a clean-clone CI (2026-12-25),
    when the count was ``V * (1 + V // 64)`` and the file took 22-32 s of CPU to be found
    unreachable."""
    text = COMB.read_text()
    t0 = time.process_time()
    with limits.override(max_validation_work=limit), pytest.raises(ScenarioError) as info:
        loads(text)
    assert time.process_time() - t0 < 10.0  # a guard: about 0.3 s here (2-core VM)
    err = info.value
    assert err.field == "robots[12].goal"
    assert "exact radius 0.333333 m" in str(err)
    assert f"more than the limit of {limit} (zonoenv.limits max_validation_work" in str(err)
    assert "reflex" in str(err)  # it names the costliest polygon
