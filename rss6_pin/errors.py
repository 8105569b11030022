"""Exceptions of rss6-pin.

Every error the package raises derives from :class:`Rss6Error` and from the
built-in exception it refines, so ``except ValueError`` keeps working for a
caller who does not know this package.
"""

from __future__ import annotations

from collections.abc import Sequence


class Rss6Error(Exception):
    """Root of every error raised by rss6-pin."""


class DesignError(Rss6Error, ValueError):
    """A design parameter is out of its valid range.

    Attributes
    ----------
    field : str
        Name of the offending :class:`~rss6_pin.Design` field.
    value : object
        The value that was refused.
    """

    def __init__(self, field: str, value: object, reason: str) -> None:
        self.field = field
        self.value = value
        super().__init__(f"design field {field!r} = {value!r}: {reason}")


class InvalidInputError(Rss6Error, ValueError):
    """An argument is malformed (wrong shape, NaN, non-orthonormal rotation...)."""

    def __init__(self, field: str, value: object, reason: str) -> None:
        self.field = field
        self.value = value
        super().__init__(f"{field} = {value!r}: {reason}")


class OutputError(Rss6Error, OSError):
    """An output file or folder that cannot be written (the CLI's exit code 1, as for every file error)."""

    def __init__(self, field: str, value: object, reason: str) -> None:
        self.field = field
        self.value = value
        super().__init__(f"{field} = {value!r}: {reason}")

    def __str__(self) -> str:  # OSError's own __str__ would print the arguments as a tuple
        return str(self.args[0])


class UnreachablePoseError(Rss6Error, ValueError):
    """A platform pose that at least one leg cannot reach (Γ_i < 0, Eq. 4).

    Attributes
    ----------
    legs : tuple of int
        One-based indices of the failing legs (of the first failing pose).
    gammas : tuple of float
        Their Γ_i values [m²].
    pose_index : int or None
        Index of the first failing pose in a batch, None for a single pose.
    """

    def __init__(
        self,
        legs: Sequence[int],
        gammas: Sequence[float],
        pose_index: int | None = None,
    ) -> None:
        self.legs = tuple(int(leg) for leg in legs)
        self.gammas = tuple(float(g) for g in gammas)
        self.pose_index = pose_index
        where = "" if pose_index is None else f"pose {pose_index}: "
        detail = ", ".join(
            f"leg {leg}: Γ = {g:.3g} m² < 0" for leg, g in zip(self.legs, self.gammas, strict=False)
        )
        super().__init__(f"{where}{detail}; the pose is out of reach")


class SingularPoseError(Rss6Error, ValueError):
    """A pose at (or numerically at) a singularity of the mechanism.

    Attributes
    ----------
    kind : str
        ``"type I"`` (a leg folded or stretched, J_q singular), ``"type II"``
        (J_x or the closure Jacobian singular) or a short description.
    condition_number : float
        Condition number of the matrix that could not be inverted.
    """

    def __init__(self, kind: str, condition_number: float, limit: float) -> None:
        self.kind = kind
        self.condition_number = float(condition_number)
        self.limit = float(limit)
        super().__init__(
            f"{kind} singularity: condition number {condition_number:.3g} "
            f"exceeds the limit {limit:.3g}"
        )


class ConvergenceError(Rss6Error, RuntimeError):
    """An iterative solve did not reach its tolerance.

    Attributes
    ----------
    iterations : int
        Iterations performed.
    residual : float
        Final residual, in the units the message states.
    """

    def __init__(self, what: str, iterations: int, residual: float, tolerance: float) -> None:
        self.iterations = int(iterations)
        self.residual = float(residual)
        self.tolerance = float(tolerance)
        super().__init__(
            f"{what} did not converge: residual {residual:.3g} > tolerance "
            f"{tolerance:.3g} after {iterations} iterations"
        )


class SimulationDivergedError(Rss6Error, RuntimeError):
    """A closed-loop simulation left the physically meaningful region.

    Attributes
    ----------
    time_s : float
        Simulated time at which the run was stopped [s].
    state : dict
        A readable snapshot of the state when it stopped.
    """

    def __init__(self, time_s: float, reason: str, state: dict) -> None:
        self.time_s = float(time_s)
        self.state = dict(state)
        shown = ", ".join(f"{k} = {v}" for k, v in self.state.items())
        super().__init__(f"simulation stopped at t = {time_s:.4f} s: {reason} ({shown})")
