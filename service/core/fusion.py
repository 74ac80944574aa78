"""Fusing a wearable node's IMU and RSSI readings into a position with an honest uncertainty.

Each node (helmet, glove) carries an IMU and a radio; fixed anchors around the cell hear it.
The filter is an extended Kalman filter per node with state (position, velocity) [m, m/s]:

* predict with the IMU's acceleration (cell frame, gravity removed) as the input, its
  noise ``accel_sigma`` [m/s^2] driving the process noise;
* update with one range per anchor from the log-distance path-loss model
  ``rssi = rssi_at_1m - 10 n log10(d / 1 m) + e``, ``e ~ N(0, rssi_sigma)`` [dBm]; the range
  noise follows from it by the delta method (``sigma_d = d ln(10) rssi_sigma / (10 n)``).

The angular rate is carried in the readings but not used for a point position. The
reported ``sigma`` [m] is the square root of the largest eigenvalue of the position
covariance: the envelope grows by 3 sigma around the fused keypoint.
"""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np

from .geometry import FloatArray

# A documented default radio and IMU (the noise model the scenarios simulate).
ANCHORS = np.array([  # fixed receivers at the corners of a 0.8 m frame around the cell [m]
    [-0.1, -0.1, 0.0], [0.7, -0.1, 0.0], [-0.1, 0.8, 0.0], [0.7, 0.8, 0.0],
    [-0.1, -0.1, 0.9], [0.7, -0.1, 0.9], [-0.1, 0.8, 0.9], [0.7, 0.8, 0.9],
])
RSSI_AT_1M = -45.0  # received power at 1 m [dBm]
PATH_LOSS_EXPONENT = 2.0  # free-space-like indoor exponent [-]
RSSI_SIGMA = 1.0  # shadowing noise [dB]
ACCEL_SIGMA = 0.05  # accelerometer noise after calibration [m/s^2]
GYRO_SIGMA = 0.01  # gyroscope noise [rad/s] (carried, unused)


def rssi_to_range(rssi: FloatArray) -> FloatArray:
    """Range [m] from received power [dBm] by the log-distance model."""
    return np.asarray(10.0 ** ((RSSI_AT_1M - np.asarray(rssi, float)) / (10.0 * PATH_LOSS_EXPONENT)))


def range_to_rssi(d: FloatArray) -> FloatArray:
    """Received power [dBm] at range ``d`` [m] (noise-free)."""
    return np.asarray(RSSI_AT_1M - 10.0 * PATH_LOSS_EXPONENT * np.log10(np.maximum(np.asarray(d, float), 1e-3)))


@dataclass
class NodeFilter:
    """EKF of one node: ``x`` = (p, v) [m, m/s], covariance ``P``, time of the last reading [s]."""

    x: FloatArray = field(default_factory=lambda: np.array([0.3, 0.3, 0.3, 0.0, 0.0, 0.0]))
    P: FloatArray = field(default_factory=lambda: np.diag([1.0, 1.0, 1.0, 0.25, 0.25, 0.25]))
    t: float | None = None
    anchors: FloatArray = field(default_factory=lambda: ANCHORS.copy())

    @property
    def position(self) -> FloatArray:
        """Fused position [m]."""
        return np.asarray(self.x[:3])

    @property
    def sigma(self) -> float:
        """Largest standard deviation of the position [m]."""
        return float(np.sqrt(np.max(np.linalg.eigvalsh(self.P[:3, :3]))))

    def predict(self, accel: FloatArray, dt: float) -> None:
        """Advance by ``dt`` [s] with the measured acceleration [m/s^2]."""
        if dt <= 0:
            return
        F = np.eye(6)
        F[:3, 3:] = dt * np.eye(3)
        B = np.vstack([0.5 * dt**2 * np.eye(3), dt * np.eye(3)])
        self.x = F @ self.x + B @ np.asarray(accel, float)
        self.P = F @ self.P @ F.T + (B @ B.T) * ACCEL_SIGMA**2 + np.eye(6) * 1e-9

    def update(self, rssi: FloatArray) -> None:
        """Correct with one RSSI reading [dBm] per anchor (NaN for an anchor that heard nothing)."""
        rssi = np.asarray(rssi, float)
        for k in np.flatnonzero(np.isfinite(rssi)):
            d_meas = float(rssi_to_range(rssi[k]))
            diff = self.x[:3] - self.anchors[k]
            d_pred = max(float(np.linalg.norm(diff)), 1e-6)
            H = np.zeros((1, 6))
            H[0, :3] = diff / d_pred
            r = (d_meas * np.log(10.0) * RSSI_SIGMA / (10.0 * PATH_LOSS_EXPONENT)) ** 2
            S = float((H @ self.P @ H.T)[0, 0]) + r
            K = (self.P @ H.T) / S
            self.x = self.x + (K * (d_meas - d_pred)).ravel()
            self.P = (np.eye(6) - K @ H) @ self.P

    def step(self, t: float, accel: FloatArray, rssi: FloatArray) -> None:
        """One reading at time ``t`` [s]: predict from the previous reading, then update."""
        if self.t is not None:
            self.predict(accel, t - self.t)
        self.t = t
        self.update(rssi)


def simulate_reading(p: FloatArray, a: FloatArray, rng: np.random.Generator) -> dict[str, list[float]]:
    """Raw readings of a node at position ``p`` [m] with true acceleration ``a`` [m/s^2], per the noise model."""
    d = np.linalg.norm(ANCHORS - np.asarray(p, float), axis=1)
    return {
        "accel": (np.asarray(a, float) + rng.normal(0, ACCEL_SIGMA, 3)).tolist(),
        "gyro": rng.normal(0, GYRO_SIGMA, 3).tolist(),
        "rssi": (range_to_rssi(d) + rng.normal(0, RSSI_SIGMA, len(d))).tolist(),
    }
