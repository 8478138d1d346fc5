"""One exception tree for hybridnav.

``HybridnavError`` is the root; every error a user can cause or meet derives from it and also
from the closest builtin, so ``except ValueError`` keeps working for callers who do not know us.
"""

from __future__ import annotations

from typing import Any

__all__ = [
    "HybridnavError",
    "ScenarioError",
    "NumericalError",
    "ZenoError",
    "DependencyNotInstalled",
    "CheckFailed",
]


class HybridnavError(Exception):
    """Root of every hybridnav error."""


class ScenarioError(HybridnavError, ValueError):
    """Bad input: a scenario (or other input file) breaks a rule.

    Parameters
    ----------
    message : str
        What rule was broken and what value was found.
    path : str, optional
        Field path such as ``robots[0].controller.gains.K``.
    file : str, optional
        The file the value came from.
    """

    def __init__(self, message: str, *, path: str | None = None, file: str | None = None):
        self.message = message
        self.path = path
        self.file = file
        super().__init__(self.__str__())

    def __str__(self) -> str:
        where = ": ".join(p for p in (self.file, self.path) if p)
        return f"{where}: {self.message}" if where else self.message


class NumericalError(HybridnavError, ArithmeticError):
    """The run could not go on (non-finite state, divergence)."""

    def __init__(
        self,
        message: str,
        *,
        t: float | None = None,
        robot: str | None = None,
        mode: str | None = None,
        x: Any = None,
    ):
        self.message = message
        self.t = t
        self.robot = robot
        self.mode = mode
        self.x = x
        super().__init__(self.__str__())

    def __str__(self) -> str:
        parts = []
        if self.t is not None:
            parts.append(f"t={self.t:.6g}")
        if self.robot is not None:
            parts.append(f"robot={self.robot}")
        if self.mode is not None:
            parts.append(f"mode={self.mode}")
        return f"{self.message} ({', '.join(parts)})" if parts else self.message


class ZenoError(NumericalError):
    """Too many switches in too short a time (Zeno or chattering beyond the configured bound)."""


class DependencyNotInstalled(HybridnavError, ImportError):
    """An optional dependency is missing; the message says how to install it."""

    def __init__(self, package: str, extra: str, purpose: str):
        self.package = package
        self.extra = extra
        super().__init__(
            f"{purpose} needs the optional package {package!r}; install it with "
            f"`pip install 'hybridnav[{extra}]'`"
        )


class CheckFailed(HybridnavError):
    """A requested check failed (``--fail-on unsafe``, ``reproduce --check``): exit code 4."""
