import numpy as np
from hypothesis import given
from hypothesis import strategies as st

from service.core.quintic import boundary_matrix, evaluate, quintic_coefficients, quintic_coefficients_matrix

val = st.floats(-2.0, 2.0)
dur = st.floats(0.05, 5.0)


@given(val, val, val, val, val, val, dur)
def test_closed_form_equals_matrix_form(u0, v0, a0, u1, v1, a1, T):
    c1 = quintic_coefficients(u0, v0, a0, u1, v1, a1, T)
    c2 = quintic_coefficients_matrix(u0, v0, a0, u1, v1, a1, T)
    np.testing.assert_allclose(c1, c2, rtol=1e-7, atol=1e-7 * max(1.0, 1 / T**5))


@given(val, val, val, val, val, val, dur)
def test_boundary_conditions_hold(u0, v0, a0, u1, v1, a1, T):
    c = quintic_coefficients(u0, v0, a0, u1, v1, a1, T)
    p, v, a = evaluate(c, np.array([0.0, T]))
    np.testing.assert_allclose(p, [u0, u1], atol=1e-9)
    np.testing.assert_allclose(v, [v0, v1], atol=1e-8)
    np.testing.assert_allclose(a, [a0, a1], atol=1e-7)


def test_vector_coefficients_and_matrix_rows():
    c = quintic_coefficients([0, 0, 0], [0, 0, 0], [0, 0, 0], [1, 2, 3], [0, 0, 0], [0, 0, 0], 2.0)
    assert c.shape == (6, 3)
    p, v, a = evaluate(c, np.array([1.0]))
    np.testing.assert_allclose(p[0], [0.5, 1.0, 1.5])  # rest-to-rest is symmetric
    M = boundary_matrix(0.0, 2.0)
    np.testing.assert_allclose(M @ c[:, 0], [0, 1, 0, 0, 0, 0], atol=1e-12)
