"""The packaged example problem and SCOTS v0.2's golden result for it (``data/``).

``data/scots_unicycle_1x1.toml`` is the 1 x 1 m unicycle reach-avoid problem
(21 x 21 x 125 cells, 341 inputs) and ``data/scots_unicycle_1x1.npz`` what
SCOTS v0.2 computes for it (``data/README.md`` gives the rules and the file's
keys: ``value`` ``(125, 21, 21)`` uint16 indexed ``[theta, y, x]``, 65535 where
the target cannot be reached). Both ship in the wheel, so ``zonoenv synth
--example`` solves the problem and checks the result cell for cell from any
install; in the repository the same files are ``examples/problems/`` and
``tests/data/reference/`` (a test keeps the copies identical).
"""

from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np

DATA = Path(__file__).resolve().parent / "data"
EXAMPLE_PROBLEM = DATA / "scots_unicycle_1x1.toml"
EXAMPLE_REFERENCE = DATA / "scots_unicycle_1x1.npz"
_UNREACHABLE = 65535


@dataclass(frozen=True)
class ReferenceCheck:
    """How a controller's value function compares with a SCOTS reference.

    Attributes:
        cells: cells compared.
        differ: cells whose value differs (0: equal cell for cell).
        first: up to five differing cells, ``(theta, y, x)`` indices.
        winning: winning cells of the controller.
    """

    cells: int
    differ: int
    first: tuple[tuple[int, int, int], ...]
    winning: int

    @property
    def ok(self) -> bool:
        """True when every cell's value equals the reference's."""
        return self.differ == 0


def compare_with_reference(ctrl: Any, reference: str | Path = EXAMPLE_REFERENCE) -> ReferenceCheck:
    """Compare ``ctrl.value_tyx`` ``(n_theta, n_y, n_x)`` (-1 unreachable) with a reference file.

    Raises:
        ValueError: the reference has no ``value`` array or another shape than the controller's.
    """
    with np.load(reference, allow_pickle=False) as data:
        if "value" not in data.files:
            raise ValueError(f"{reference}: no 'value' array (keys {data.files})")
        expected = data["value"].astype(np.int64)
    got = np.asarray(ctrl.value_tyx).astype(np.int64)
    if expected.shape != got.shape:
        raise ValueError(
            f"{reference}: value has shape {expected.shape}, the controller {got.shape}"
        )
    expected[expected == _UNREACHABLE] = -1
    bad = np.argwhere(got != expected)
    return ReferenceCheck(
        cells=int(got.size),
        differ=len(bad),
        first=tuple(tuple(int(i) for i in row) for row in bad[:5]),
        winning=int((got >= 0).sum()),
    )
