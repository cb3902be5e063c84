"""The paper's online half: prediction, detection (Alg. 3), local search (11), REG/DET (Alg. 4)."""

from __future__ import annotations

from controllers.coordination.policy import AbstractionController

__all__ = ["AbstractionController"]
