"""Property-based fuzzing of the public API and of the command line (Hypothesis).

For arbitrary finite and non-finite inputs of the declared types and shapes, every call either returns finite
values of the documented shape or raises an ``Rss6Error`` (never a built-in error, a NaN or an inf); the CLI
never prints a traceback and exits with 0, 1 or 2 only.  The runs are derandomised so that CI sees the same
examples every time; each property gets a few dozen examples (the catalogue in test_bad_inputs.py names the
individual cases).
"""

from __future__ import annotations

import numpy as np
import pytest
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st
from hypothesis.extra.numpy import arrays

from rss6_pin import Design, forward_kinematics, gamma, home_pose, inverse_kinematics, rpy, zyz
from rss6_pin.cli.app import main
from rss6_pin.dynamics.decoupled import DecoupledModel
from rss6_pin.dynamics.exact import ExactModel
from rss6_pin.errors import Rss6Error
from rss6_pin.kinematics.jacobian import jacobian, jacobian_rate, singularity_measures
from rss6_pin.kinematics.rotations import exp_so3, log_so3
from rss6_pin.kinematics.trajectory import SineTrajectory, joint_reference

#: Rates near the float range overflow inside NumPy (a RuntimeWarning) before the result is refused at the edge.
pytestmark = pytest.mark.filterwarnings("ignore:overflow encountered:RuntimeWarning",
                                        "ignore:invalid value encountered:RuntimeWarning")
D = Design.paper()
HOME, EYE = home_pose(D)
FUZZ = settings(max_examples=40, deadline=None, derandomize=True, database=None,
                suppress_health_check=[HealthCheck.too_slow, HealthCheck.function_scoped_fixture])

#: Any float, with the edge cases weighted in: NaN, ±inf, huge, tiny, and the small values where poses live.
ANY = st.one_of(st.floats(allow_nan=True, allow_infinity=True), st.sampled_from([0.0, -0.0, 1e308, -1e308, 1e-308]),
                st.floats(-0.2, 0.2))
SMALL = st.floats(-0.05, 0.05)


def vectors(size: int, elements=ANY):
    return arrays(np.float64, size, elements=elements)


def offsets():
    """Positions near home (most reachable) or anywhere."""
    return st.one_of(vectors(3, SMALL).map(lambda d: HOME + d), vectors(3))


def rotations():
    """Proper rotations (small and large angles) or arbitrary 3×3 arrays."""
    return st.one_of(vectors(3, st.floats(-0.3, 0.3)).map(lambda a: rpy(*a)),
                     vectors(3, st.floats(-10, 10)).map(lambda a: zyz(*a)), arrays(np.float64, (3, 3), elements=ANY))


def _finite(value, shape) -> None:
    array = np.asarray(value, dtype=float)
    assert array.shape == shape, (array.shape, shape)
    assert np.all(np.isfinite(array)), array


def _either(call, *shapes) -> None:
    """``call()`` returns finite arrays of ``shapes`` (one or a tuple), or raises an Rss6Error."""
    try:
        result = call()
    except Rss6Error as exc:
        assert str(exc) and exc.to_dict()["error"]
        return
    results = result if len(shapes) > 1 else (result,)
    for value, shape in zip(results, shapes, strict=True):
        _finite(value, shape)


@FUZZ
@given(offsets(), rotations())
def test_inverse_kinematics_gamma_and_jacobian(position, rotation):
    _either(lambda: inverse_kinematics(D, position, rotation), (6,))
    _either(lambda: gamma(D, position, rotation), (6,))
    _either(lambda: jacobian(D, position, rotation), (6, 6))


@FUZZ
@given(offsets(), rotations(), vectors(6, st.one_of(ANY, st.floats(-1, 1))))
def test_jacobian_rates(position, rotation, twist):
    _either(lambda: jacobian_rate(D, position, rotation, twist), (6, 6), (6, 6))


@FUZZ
@given(offsets(), rotations())
def test_singularity_measures_are_finite_or_an_infinite_condition(position, rotation):
    try:
        measures = singularity_measures(D, position, rotation)
    except Rss6Error:
        return
    assert np.isfinite(measures.det_jq) and np.isfinite(measures.det_jx)
    assert measures.condition >= 1.0  # inf exactly at a singularity (documented), never NaN


@FUZZ
@given(vectors(6, st.one_of(ANY, st.floats(-0.5, 0.5))))
def test_forward_kinematics(theta):
    _either(lambda: forward_kinematics(D, theta), (3,), (3, 3))


@FUZZ
@given(ANY, ANY, ANY, vectors(3, ANY))
def test_rotations(a, b, c, w):
    _either(lambda: rpy(a, b, c), (3, 3))
    _either(lambda: zyz(a, b, c), (3, 3))
    _either(lambda: exp_so3(w), (3, 3))
    _either(lambda: log_so3(rpy(a % 3.0, b % 1.5, c % 3.0)), (3,))


@pytest.fixture(scope="module")
def exact():
    return ExactModel(D)


@FUZZ
@given(offsets(), rotations(), vectors(6, st.one_of(ANY, st.floats(-0.5, 0.5))),
       vectors(6, st.one_of(ANY, st.floats(-5, 5))))
def test_exact_dynamics(exact, position, rotation, twist, twist_dot):
    _either(lambda: exact.inverse_dynamics(position, rotation, twist, twist_dot), (6,))
    _either(lambda: exact.forward_dynamics(position, rotation, twist, twist_dot), (6,))


@FUZZ
@given(vectors(6, st.one_of(ANY, st.floats(-0.3, 0.3))), vectors(6, st.one_of(ANY, st.floats(-1, 1))))
def test_decoupled_model(theta, theta_dot):
    def terms():
        t = DecoupledModel(D).evaluate(theta, theta_dot)
        return t.mass_matrix, t.bias
    _either(terms, (6, 6), (6,))


DESIGN_FIELDS = ("l1", "l2", "r_b", "r_p", "m_l1", "m_p", "rotor_inertia", "payload_mass", "gravity_mps2")


@FUZZ
@given(st.sampled_from(DESIGN_FIELDS), st.one_of(ANY, st.floats(0.0, 2.0), st.text(max_size=3), st.booleans()))
def test_designs_are_built_whole_or_refused(field, value):
    try:
        design = Design(**{field: value})
    except Rss6Error:
        return
    _finite(design.z_home, ())
    _either(lambda: inverse_kinematics(design, *home_pose(design)), (6,))
    _either(lambda: ExactModel(design).gravity_torque(np.zeros(6)), (6,))


@FUZZ
@given(vectors(3, st.one_of(ANY, st.floats(-0.05, 0.05))), st.one_of(ANY, st.floats(0.01, 5.0)),
       vectors(4, st.one_of(ANY, st.floats(0, 10))))
def test_trajectories(amplitude, frequency, times):
    def sampled():
        path = SineTrajectory(tuple(amplitude), (0.0, 0.0, 0.0), frequency)
        refs = joint_reference(D, path.sample(D, times))
        return refs.theta_rad, refs.theta_dot, refs.theta_ddot
    _either(sampled, (4, 6), (4, 6), (4, 6))


TOKENS = st.sampled_from([
    "ik", "fk", "jacobian", "urdf", "--position", "--offset", "--rpy", "--zyz", "--theta", "--branch", "--length",
    "--json", "--payload", "--guess-offset", "--guess-rpy", "--help", "0", "1", "-1", "-1e-3", "1e308", "-1e308",
    "nan", "inf", "-inf", "abc", "", "90", "-90", "500", "1,2", "--", "-", "0x10", "1e-400", "θ",
])


@settings(max_examples=150, deadline=None, derandomize=True, database=None,
          suppress_health_check=[HealthCheck.function_scoped_fixture])
@given(st.lists(st.one_of(TOKENS, st.text(max_size=4)), max_size=12))
def test_the_command_line_never_prints_a_traceback(capsys, argv):
    code = main(argv)
    out, err = capsys.readouterr()
    assert code in (0, 1, 2), (argv, code)
    assert "Traceback" not in out + err
    if code:
        assert err.strip().splitlines()[-1].startswith(("rss6", "{")), err


EXACT = ExactModel(D)


def _outcome(call, engine: str):
    """``call(engine)``'s result, or the type of the Rss6Error it raised."""
    try:
        return call(engine)
    except Rss6Error as exc:
        return type(exc)


@FUZZ
@given(offsets(), rotations(), vectors(6, st.one_of(ANY, st.floats(-0.5, 0.5))), vectors(6, st.floats(-5, 5)))
def test_the_exact_models_two_engines_agree_or_refuse_alike(position, rotation, twist, twist_dot):
    """Compiled and reference paths of the platform calls: the same refusal, or the same numbers (to 1e-9 of the
    result's size: near a singularity both lose digits, by the same condition number)."""
    calls = (lambda e: EXACT.inverse_dynamics(position, rotation, twist, twist_dot, engine=e),
             lambda e: EXACT.forward_dynamics(position, rotation, twist, 0.1 * twist_dot, engine=e),
             lambda e: EXACT.assemble(position, rotation, twist, engine=e).v)
    for call in calls:
        mine, ref = _outcome(call, "numba"), _outcome(call, "numpy")
        if isinstance(mine, type) or isinstance(ref, type):
            assert mine == ref, (mine, ref)
        else:  # an overflowing twist overflows both alike
            np.testing.assert_array_equal(np.isfinite(mine), np.isfinite(ref))
            finite = np.isfinite(ref)
            np.testing.assert_allclose(mine[finite], ref[finite], rtol=0,
                                       atol=1e-9 * max(1.0, np.abs(ref[finite]).max(initial=0.0)))
