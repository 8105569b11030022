"""Exceptions of rss6-pin.

Every error the package raises derives from :class:`Rss6Error` and from the
built-in exception it refines, so ``except ValueError`` keeps working for a
caller who does not know this package.  Every error names what was refused:
``field`` (the argument or quantity), ``value`` (what it was) and ``rule`` (the
limit it broke), which :meth:`Rss6Error.to_dict` gives as one record (the CLI's
``--json`` errors).
"""

from __future__ import annotations

import math
from collections.abc import Sequence


class Rss6Error(Exception):
    """Root of every error raised by rss6-pin.

    Attributes
    ----------
    field : str
        The argument, design field or quantity that was refused.
    value : object
        Its value (or a short description of it).
    rule : str
        The rule or limit it broke.
    """

    field: str = ""
    value: object = None
    rule: str = ""

    def to_dict(self) -> dict:
        """``{"error": class name, "field": ..., "value": ..., "rule": ..., "message": ...}``, JSON-ready."""
        return {"error": type(self).__name__, "field": self.field, "value": _jsonable(self.value),
                "rule": self.rule, "message": str(self)}

    def __reduce__(self):
        # Errors cross process boundaries (a sweep's workers, a process pool): rebuild them from their state,
        # not by calling __init__ again with the message alone.
        return _rebuild, (type(self), str(self), dict(self.__dict__))


def _rebuild(cls: type, message: str, state: dict) -> Rss6Error:
    error = cls.__new__(cls)
    Exception.__init__(error, message)
    error.__dict__.update(state)
    return error


class _Refusal(Rss6Error):
    """An input refused by a rule: ``field = value: rule``."""

    prefix = ""

    def __init__(self, field: str, value: object, reason: str) -> None:
        self.field, self.value, self.rule = field, value, reason
        super().__init__(f"{self.prefix}{field} = {value!r}: {reason}")

    def __str__(self) -> str:  # OSError's own __str__ would print the arguments as a tuple
        return str(self.args[0])


class DesignError(_Refusal, ValueError):
    """A design parameter is out of its valid range, or the design cannot be a working machine.

    Attributes
    ----------
    field : str
        Name of the offending :class:`~rss6_pin.Design` field.
    value : object
        The value that was refused.
    """

    prefix = "design field "

    def __init__(self, field: str, value: object, reason: str) -> None:
        super().__init__(field, value, reason)
        self.args = (f"design field {field!r} = {value!r}: {reason}",)


class InvalidInputError(_Refusal, ValueError):
    """An argument is malformed (wrong type or shape, NaN, non-orthonormal rotation, out of range...)."""


class OutputError(_Refusal, OSError):
    """An output file or folder that cannot be written (the CLI's exit code 1, as for every file error)."""


class ResultRangeError(_Refusal, ArithmeticError):
    """A result that would not be finite (an overflow), refused at the edge instead of returned as inf or NaN."""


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
        self.field = "pose" if pose_index is None else f"pose[{pose_index}]"
        self.value = {f"leg {leg}": g for leg, g in zip(self.legs, self.gammas, strict=True)}
        self.rule = "Γ_i >= 0 for every leg (Eq. 4)"
        where = "" if pose_index is None else f"pose {pose_index}: "
        detail = ", ".join(
            f"leg {leg}: Γ = {g * 1e6:.4g} mm² < 0" for leg, g in zip(self.legs, self.gammas, strict=False)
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
    limit : float
        The largest condition number accepted.
    """

    def __init__(self, kind: str, condition_number: float, limit: float) -> None:
        self.kind = kind
        self.condition_number = float(condition_number)
        self.limit = float(limit)
        self.field, self.value = "pose", self.condition_number
        self.rule = f"{kind}: condition number <= {self.limit:.3g}"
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
        self.field, self.value, self.rule = what, self.residual, f"residual <= {self.tolerance:.3g}"
        super().__init__(
            f"{what} did not converge: residual {residual:.3g} > tolerance "
            f"{tolerance:.3g} after {iterations} iterations"
        )


class AssemblyModeError(ConvergenceError):
    """Forward kinematics converged, but to another assembly mode (some legs on the other elbow branch).

    Attributes
    ----------
    legs : tuple of int
        One-based legs on the other branch.
    branch : int
        The branch δ that was asked for.
    """

    def __init__(self, what: str, legs: Sequence[int], branch: int, iterations: int) -> None:
        self.legs = tuple(int(leg) for leg in legs)
        self.branch = int(branch)
        self.iterations = int(iterations)
        self.residual, self.tolerance = 0.0, 0.0
        self.field, self.value = what, list(self.legs)
        self.rule = f"every leg on the elbow branch δ = {self.branch:+d}"
        Exception.__init__(self, f"{what} reached another assembly mode: legs {list(self.legs)} are on the other "
                                 f"elbow branch (asked for δ = {self.branch:+d}); start nearer the wanted pose")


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
        self.field, self.value, self.rule = "simulation", self.time_s, reason
        shown = ", ".join(f"{k} = {v}" for k, v in self.state.items())
        super().__init__(f"simulation stopped at t = {time_s:.4f} s: {reason} ({shown})")


def _jsonable(value: object) -> object:
    """``value`` as something ``json.dumps(allow_nan=False)`` writes: numbers, text, lists, dicts."""
    if isinstance(value, bool | int | str) or value is None:
        return value
    if isinstance(value, float):
        return value if math.isfinite(value) else str(value)
    if isinstance(value, dict):
        return {str(k): _jsonable(v) for k, v in value.items()}
    if isinstance(value, list | tuple):
        return [_jsonable(v) for v in value]
    try:
        return _jsonable(float(value))  # NumPy scalars
    except (TypeError, ValueError):
        return repr(value)


class ClusterError(Rss6Error, RuntimeError):
    """A Dask cluster that does not answer as one, has no worker, or stops finishing tasks (the job stops; the
    chunks it finished are kept for a rerun)."""

    def __init__(self, address: str, reason: str) -> None:
        self.field, self.value, self.rule = "scheduler", address, reason
        super().__init__(f"the Dask scheduler at {address} {reason}")


class JobFailedError(Rss6Error, RuntimeError):
    """A job that wrote its files but none of whose runs gave a result (every one diverged, say): the files say
    why each stopped, and the command exits with an error."""

    def __init__(self, job: str, folder: str, reason: str) -> None:
        self.field, self.value, self.rule = "job", job, reason
        super().__init__(f"rss6 {job}: {reason} (the record of every run is in {folder})")


class MeshcatMissingError(Rss6Error, ImportError):
    """meshcat is not installed (the viewer and the reports' 3-D scenes need it)."""

    def __init__(self) -> None:
        self.field, self.value, self.rule = "meshcat", None, "is not installed: pip install meshcat"
        super().__init__("the viewer needs meshcat: pip install meshcat (or pip install -e '.' in rss6-pin)")


class BrowserNotFoundError(Rss6Error, RuntimeError):
    """No Chromium executable on this machine (screenshots and browser checks need one)."""

    def __init__(self, tried: Sequence[str]) -> None:
        self.field, self.value = "chromium", list(tried)
        self.rule = "not found on PATH: apt-get install chromium, or set RSS6_CHROMIUM"
        super().__init__(
            "no headless Chromium found (tried " + ", ".join(tried) + "); install it from the system's "
            "packages, e.g. 'sudo apt-get install chromium' (Debian/Ubuntu), or set RSS6_CHROMIUM to its path")


class BrowserError(Rss6Error, RuntimeError):
    """Chromium ran but wrote no screenshot (or did not finish in time)."""

    def __init__(self, page: str, reason: str) -> None:
        self.field, self.value, self.rule = "page", page, reason
        super().__init__(f"{page}: {reason}")
