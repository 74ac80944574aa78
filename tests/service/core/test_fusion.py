import numpy as np

from service.core.fusion import NodeFilter, range_to_rssi, rssi_to_range, simulate_reading


def test_path_loss_model_round_trip():
    d = np.array([0.2, 0.5, 1.0, 2.0])
    np.testing.assert_allclose(rssi_to_range(range_to_rssi(d)), d)


def test_filter_converges_on_a_known_trajectory_within_its_reported_uncertainty():
    """A hand moving on a circle at 0.4 m/s, read at 100 Hz with the documented noise model."""
    rng = np.random.default_rng(3)
    f = NodeFilter()
    radius, omega, dt = 0.15, 0.4 / 0.15, 0.01
    errors, sigmas = [], []
    for k in range(600):
        t = k * dt
        p = np.array([0.3 + radius * np.cos(omega * t), 0.3 + radius * np.sin(omega * t), 0.3])
        a = -omega**2 * (p - np.array([0.3, 0.3, 0.3]))
        r = simulate_reading(p, a, rng)
        f.step(t, r["accel"], r["rssi"])
        errors.append(float(np.linalg.norm(f.position - p)))
        sigmas.append(f.sigma)
    errors, sigmas = np.array(errors[100:]), np.array(sigmas[100:])  # after one second
    assert np.median(errors) < 0.03  # converged: centimetres, from a 1 m prior
    # honest: the error stays within 3 sigma (per axis bound applied to the norm, sqrt(3) slack)
    assert np.mean(errors <= 3 * np.sqrt(3) * sigmas) >= 0.99
    assert np.mean(errors <= 3 * sigmas) >= 0.9
    assert sigmas.max() < 0.05  # and the uncertainty it reports is not inflated to hide errors
