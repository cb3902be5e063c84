"""Rendering (pygame, headless), figures (matplotlib), and the show / scenarios / demo commands."""

from __future__ import annotations

import sys

import numpy as np
import pytest

import zonoenv
from zonoenv import cli
from zonoenv.errors import DependencyNotInstalled

PNG_MAGIC = b"\x89PNG\r\n\x1a\n"


def _pixel(frame, renderer, x, y):
    px, py = renderer._px(x, y)
    return tuple(int(c) for c in frame[py, px])


def test_rgb_array_frames_show_the_scene():
    env = zonoenv.parallel_env("paper", render_mode="rgb_array")
    env.reset(seed=0)
    frame = env.render()
    assert frame.dtype == np.uint8 and frame.ndim == 3 and frame.shape[2] == 3
    h, w, _ = frame.shape
    assert w == 800 and abs(h / w - 10 / 16) < 0.03  # the workspace's aspect
    r = env._renderer
    assert _pixel(frame, r, 5.0, 2.0) == (60, 60, 60)  # inside obstacle O1
    assert _pixel(frame, r, 8.0, 5.0) == (255, 255, 255)  # free space
    assert _pixel(frame, r, 1.0, 1.95) == r.colors[0]  # robot_0's disk (off its heading line)
    env.step(dict.fromkeys(env.agents, np.array([1.0, 0.0], np.float32)))
    frame2 = env.render()
    assert _pixel(frame2, r, 1.0, 1.95) != r.colors[0]  # it moved away
    assert not np.array_equal(frame, frame2)
    env.close()
    env.close()  # idempotent


def test_human_mode_is_headless_safe_and_shows_the_rgb_frame(monkeypatch):
    """The window (SDL's dummy driver, headless) shows what rgb_array returns."""
    import pygame

    monkeypatch.setenv("SDL_VIDEODRIVER", "dummy")
    env = zonoenv.parallel_env("crossing", render_mode="human")
    ref = zonoenv.parallel_env("crossing", render_mode="rgb_array")
    env.reset(seed=0)  # renders by itself in human mode
    ref.reset(seed=0)
    u = {a: np.array([0.5, 0.3], np.float32) for a in env.agents}
    env.step(u)  # and after every step
    ref.step(u)
    frame = ref.render()
    shown = pygame.surfarray.array3d(pygame.display.get_surface()).transpose(1, 0, 2)
    assert np.array_equal(shown, frame)
    assert env.render() is None
    env.close()


def test_render_without_mode_warns_and_returns_none():
    env = zonoenv.parallel_env("paper")
    env.reset(seed=0)
    with pytest.warns(UserWarning, match="render_mode"):
        assert env.render() is None


def test_missing_pygame_says_what_to_install(monkeypatch):
    monkeypatch.setitem(sys.modules, "pygame", None)
    env = zonoenv.parallel_env("paper", render_mode="rgb_array")
    env.reset(seed=0)
    with pytest.raises(DependencyNotInstalled, match="pip install"):
        env.render()


def test_missing_matplotlib_says_what_to_install(monkeypatch):
    import matplotlib  # noqa: F401  (so that the monkeypatch below is what fails)

    from zonoenv import plotting

    monkeypatch.setitem(sys.modules, "matplotlib", None)
    with pytest.raises(DependencyNotInstalled, match="pip install"):
        plotting.draw_scenario(None, zonoenv.scenario.load("paper"))


def test_draw_scenario_draws_every_part():
    from zonoenv.plotting import draw_scenario, new_figure, robot_colors

    s = zonoenv.scenario.load("paper")
    _, ax = new_figure(s)
    draw_scenario(ax, s)
    # the workspace frame, 4 obstacles, 3 goals
    assert len(ax.patches) == 1 + len(s.obstacles) + s.n_robots
    texts = {t.get_text() for t in ax.texts}
    assert {"O1", "O4", "G0", "G2", "R0", "R2"} <= texts
    _, ax2 = new_figure(s)
    draw_scenario(ax2, s, starts=False, goals=False, labels=False)
    assert len(ax2.patches) == 1 + len(s.obstacles) and not ax2.texts and not ax2.lines
    colors = robot_colors(12)
    assert len(set(colors)) == 12 and colors[:3] == robot_colors(3)


def test_show_writes_a_png_and_prints_its_path(tmp_path, capsys):
    out = tmp_path / "maps" / "paper.png"
    assert cli.main(["show", "paper", "--out", str(out)]) == 0
    assert capsys.readouterr().out.strip() == str(out)
    assert out.read_bytes()[:8] == PNG_MAGIC


def test_show_rejects_an_unknown_scenario(capsys):
    assert cli.main(["show", "no_such_map", "--out", "x.png"]) == 2
    assert "no_such_map" in capsys.readouterr().out


def test_scenarios_lists_the_names(capsys):
    assert cli.main(["scenarios"]) == 0
    out = capsys.readouterr().out
    for name in zonoenv.scenario.available():
        assert name in out
    assert "3 robot(s)" in out
