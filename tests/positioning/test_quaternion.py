"""JPL quaternions: the Hamilton (scipy) correspondence, products and kinematics."""

import numpy as np
from scipy.spatial.transform import Rotation

from vlcsim.positioning import quaternion as jpl

QS = jpl.from_scipy(Rotation.random(20, random_state=5))


def test_jpl_hamilton_round_trip_and_matrix_meaning():
    rot = jpl.to_scipy(QS)
    # The same four numbers: scipy's G_R_I is the transpose of the JPL matrix C(q) = I_R_G.
    assert np.allclose(rot.as_matrix(), np.swapaxes(jpl.to_matrix(QS), -1, -2), rtol=0, atol=1e-15)
    assert np.allclose(jpl.from_scipy(rot), QS, rtol=0, atol=1e-15)
    assert np.allclose(jpl.from_matrix(jpl.to_matrix(QS)), QS, rtol=0, atol=1e-14)
    # JPL products compose like the matrices: C(q ⊗ p) = C(q) C(p).
    p = QS[::-1]
    assert np.allclose(jpl.to_matrix(jpl.multiply(QS, p)), jpl.to_matrix(QS) @ jpl.to_matrix(p),
                       rtol=0, atol=1e-14)
    assert np.allclose(jpl.to_matrix(jpl.multiply(QS, jpl.conjugate(QS))), np.eye(3),
                       rtol=0, atol=1e-14)


def test_quaternion_derivative_matches_the_rotation_matrix_kinematics():
    # q̇ = ½Ω(ω)q  ⇔  Ċ = −⌊ω×⌋ C for C = I_R_G and ω in frame I.
    w, h = np.random.default_rng(11).normal(size=(20, 3)), 1e-6
    qdot = 0.5 * jpl.omega_times(w, QS)
    cdot = (jpl.to_matrix(QS + h * qdot) - jpl.to_matrix(QS - h * qdot)) / (2 * h)
    assert np.allclose(cdot, -jpl.skew(w) @ jpl.to_matrix(QS), rtol=0, atol=1e-8)
