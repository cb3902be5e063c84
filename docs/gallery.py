"""Draw every scenario that loads by name into ``docs/gallery/`` and write ``docs/gallery.md``.

Run from the repository root (matplotlib needed: the ``render`` extra)::

    python docs/gallery.py [--dpi 70]

Every name of :func:`zonoenv.scenario.available` (the shipped files and every
generator, a generator with its default arguments, seed 0) is drawn by the code that
``zonoenv show`` uses (:func:`zonoenv.show.save_map`), so the pictures are the maps
the env loads. ``tests/test_docs.py`` checks that the page names every scenario.
"""

from __future__ import annotations

import argparse
import inspect
from pathlib import Path

from zonoenv.scenario import available, find_generator, load
from zonoenv.show import save_map

DOCS = Path(__file__).resolve().parent


def _parameters(name: str) -> str:
    """A generator's parameters with their defaults, or '' for a shipped file."""
    fn = find_generator(name)
    if fn is None:
        return ""
    sig = inspect.signature(fn)
    parts = [
        f"`{p.name}={p.default!r}`" if p.default is not p.empty else f"`**{p.name}`"
        for p in sig.parameters.values()
    ]
    return ", ".join(parts)


def page(names: list[str]) -> str:
    """The gallery page's Markdown for ``names`` (the images are ``gallery/NAME.png``)."""
    lines = [
        "# Scenario gallery",
        "",
        "Every scenario that loads by name (`zonoenv scenarios` lists them), drawn by",
        "`python docs/gallery.py` with the code of `zonoenv show NAME`: workspace,",
        "obstacles, robots at their start poses, goal regions (named task regions dashed).",
        "A generator is drawn with its default arguments and `seed=0`; every other seed is",
        "another map of the same kind. The schema of the files is on the",
        "[Scenarios](scenarios.md) page.",
        "",
    ]
    for name in names:
        s = load(name)
        params = _parameters(name)
        kind = "generator" if params else "shipped file"
        lines += [f"## `{name}`", "", f"*{kind}*, {s.n_robots} robot(s), "
                  f"`tau` = {s.tau} s, `max_time` = {s.max_time} s, "
                  f"R = {s.sensing_radius} m. {s.description.strip()}", ""]  # fmt: skip
        if params:
            lines += [f"Parameters: {params}.", ""]
        lines += [f"![{name}](gallery/{name}.png)", ""]
    return "\n".join(lines)


def main(argv: list[str] | None = None) -> int:
    """Draw the maps and write the page; returns the exit status."""
    p = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    p.add_argument("--dpi", type=int, default=70, help="image resolution (default 70)")
    args = p.parse_args(argv)
    names = available()
    (DOCS / "gallery").mkdir(exist_ok=True)
    for name in names:
        print(save_map(load(name), DOCS / "gallery" / f"{name}.png", dpi=args.dpi))
    (DOCS / "gallery.md").write_text(page(names), encoding="utf-8")
    print(DOCS / "gallery.md")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
