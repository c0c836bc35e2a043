"""Property tests of the pure right-hand side (hypothesis, derandomised)."""

import numpy as np
from hypothesis import given, settings
from hypothesis import strategies as st
from hypothesis.extra.numpy import arrays

from quadsim import QuadrotorParameters, quadrotor_ode_6dof

PARAMS = QuadrotorParameters()
finite = st.floats(-50.0, 50.0, allow_nan=False, allow_infinity=False)
angle = st.floats(-3.5, 3.5, allow_nan=False)
pitch = st.floats(-1.5, 1.5, allow_nan=False)


@st.composite
def states(draw, n=None):
    shape = (12,) if n is None else (n, 12)
    x = draw(arrays(np.float64, shape, elements=finite))
    x[..., 6] = draw(arrays(np.float64, shape[:-1], elements=angle)) if n else draw(angle)
    x[..., 7] = draw(arrays(np.float64, shape[:-1], elements=pitch)) if n else draw(pitch)
    return x


@settings(derandomize=True, max_examples=200, deadline=None)
@given(x=states(), u=arrays(np.float64, (4,), elements=finite))
def test_finite_inputs_away_from_gimbal_lock_give_finite_derivatives(x, u):
    dx = quadrotor_ode_6dof(x, u, 0.0, PARAMS)
    assert dx.shape == (12,)
    assert np.isfinite(dx).all()
    # Kinematic identity: position rate has the speed of the body velocity (R_eb is a rotation).
    np.testing.assert_allclose(
        np.linalg.norm(dx[:3]), np.linalg.norm(x[3:6]), rtol=1e-12, atol=1e-12
    )


@settings(derandomize=True, max_examples=50, deadline=None)
@given(x=states(n=7), u=arrays(np.float64, (7, 4), elements=finite))
def test_batched_call_equals_per_vehicle_call_bit_for_bit(x, u):
    batched = quadrotor_ode_6dof(x, u, 0.0, PARAMS)
    single = np.array([quadrotor_ode_6dof(x[i], u[i], 0.0, PARAMS) for i in range(7)])
    np.testing.assert_array_equal(batched, single)
    # Broadcasting one control over many states.
    np.testing.assert_array_equal(
        quadrotor_ode_6dof(x, u[0], 0.0, PARAMS),
        np.array([quadrotor_ode_6dof(x[i], u[0], 0.0, PARAMS) for i in range(7)]),
    )


def test_leading_axes_broadcast_to_common_shape():
    x = np.zeros((3, 1, 12))
    u = np.zeros((5, 4))
    assert quadrotor_ode_6dof(x, u, 0.0, PARAMS).shape == (3, 5, 12)


def test_wrong_trailing_axis_is_refused():
    import pytest

    with pytest.raises(ValueError, match=r"x must have shape \(\.\.\., 12\)"):
        quadrotor_ode_6dof(np.zeros(11), np.zeros(4), 0.0, PARAMS)
    with pytest.raises(ValueError, match=r"u must have shape \(\.\.\., 4\)"):
        quadrotor_ode_6dof(np.zeros(12), np.zeros(3), 0.0, PARAMS)
