"""JPL unit quaternions (Trawny & Roumeliotis, 2005), batched over leading axes.

Convention: ``q = [q1, q2, q3, q4] = [q_vec, q_scalar]`` (scalar last) and ``q`` written
:sup:`I`:sub:`G`\\ q represents the rotation *from* frame G *to* frame I, i.e. the matrix
``C(q) = I_R_G`` maps G-coordinates to I-coordinates (``x_I = C(q) @ x_G``). Products compose like
the matrices: ``C(q ⊗ p) = C(q) @ C(p)`` (thesis Eq. 4.18 and the product below it).

JPL ↔ Hamilton (scipy): the same four numbers, read by ``scipy.spatial.transform.Rotation.from_quat``
(Hamilton, scalar last), give the rotation whose matrix is ``C(q).T`` = ``G_R_I``. So a JPL
quaternion of ``I_R_G`` *is* scipy's quaternion of ``G_R_I`` (the world-from-body rotation); only the
meaning of the matrix is transposed. :func:`to_scipy` / :func:`from_scipy` are that mapping.

Every function takes arrays of shape ``(..., 4)`` / ``(..., 3)`` and broadcasts over the leading
axes (trials, time steps), which is why they are written with numpy rather than looped over scipy.
"""

from __future__ import annotations

import numpy as np
from scipy.spatial.transform import Rotation


def skew(v: np.ndarray) -> np.ndarray:
    """⌊v×⌋ (thesis Eq. 4.17) for ``v`` of shape (..., 3): shape (..., 3, 3)."""
    v = np.asarray(v, dtype=float)
    z = np.zeros(v.shape[:-1])
    x, y, w = v[..., 0], v[..., 1], v[..., 2]
    return np.stack([np.stack([z, -w, y], -1), np.stack([w, z, -x], -1),
                     np.stack([-y, x, z], -1)], -2)


def multiply(q: np.ndarray, p: np.ndarray) -> np.ndarray:
    """JPL product ``q ⊗ p`` (thesis §4.5.1): ``C(q ⊗ p) = C(q) C(p)``."""
    q, p = np.asarray(q, dtype=float), np.asarray(p, dtype=float)
    q1, q2, q3, q4 = q[..., 0], q[..., 1], q[..., 2], q[..., 3]
    p1, p2, p3, p4 = p[..., 0], p[..., 1], p[..., 2], p[..., 3]
    return np.stack([q4 * p1 + q3 * p2 - q2 * p3 + q1 * p4,
                     -q3 * p1 + q4 * p2 + q1 * p3 + q2 * p4,
                     q2 * p1 - q1 * p2 + q4 * p3 + q3 * p4,
                     -q1 * p1 - q2 * p2 - q3 * p3 + q4 * p4], -1)


def conjugate(q: np.ndarray) -> np.ndarray:
    """Inverse of a unit quaternion: ``[-q_vec, q4]``."""
    q = np.asarray(q, dtype=float)
    return np.concatenate([-q[..., :3], q[..., 3:]], -1)


def normalize(q: np.ndarray) -> np.ndarray:
    """Unit quaternion with non-negative scalar part (q and −q are the same rotation)."""
    q = np.asarray(q, dtype=float)
    q = q / np.linalg.norm(q, axis=-1, keepdims=True)
    return np.where(q[..., 3:] < 0, -q, q)


def to_matrix(q: np.ndarray) -> np.ndarray:
    """``C(q) = (2q4² − 1)I − 2q4⌊q_vec×⌋ + 2 q_vec q_vecᵀ`` (the thesis's matrix below Eq. 4.25)."""
    q = np.asarray(q, dtype=float)
    v, w = q[..., :3], q[..., 3]
    eye = np.eye(3)
    return ((2 * w**2 - 1)[..., None, None] * eye - 2 * w[..., None, None] * skew(v)
            + 2 * v[..., :, None] * v[..., None, :])


def from_matrix(matrix: np.ndarray) -> np.ndarray:
    """JPL quaternion of ``C = I_R_G`` (inverse of :func:`to_matrix`), via scipy."""
    matrix = np.asarray(matrix, dtype=float)
    flat = matrix.reshape(-1, 3, 3)
    q = Rotation.from_matrix(np.swapaxes(flat, -1, -2)).as_quat()
    return normalize(q.reshape(matrix.shape[:-2] + (4,)))


def to_scipy(q: np.ndarray) -> Rotation:
    """scipy Rotation of ``G_R_I = C(q)ᵀ`` (same four numbers, Hamilton reading)."""
    return Rotation.from_quat(np.asarray(q, dtype=float).reshape(-1, 4))


def from_scipy(rotation: Rotation) -> np.ndarray:
    """JPL quaternion of ``I_R_G`` from a scipy Rotation of ``G_R_I``."""
    return normalize(rotation.as_quat())


def small_angle(dtheta: np.ndarray) -> np.ndarray:
    """Error quaternion ``[½ δθ, 1]`` normalized (thesis Eq. 4.43), shape (..., 4)."""
    dtheta = np.asarray(dtheta, dtype=float)
    return normalize(np.concatenate([0.5 * dtheta, np.ones(dtheta.shape[:-1] + (1,))], -1))


def omega_times(w: np.ndarray, q: np.ndarray) -> np.ndarray:
    """``Ω(ω) q`` with ``Ω(ω) = [[−⌊ω×⌋, ω], [−ωᵀ, 0]]`` (thesis Eq. 4.16), without forming Ω."""
    v, s = q[..., :3], q[..., 3:]
    return np.concatenate([-np.cross(w, v) + s * w, -np.sum(w * v, -1, keepdims=True)], -1)


def rotation_angle(q_a: np.ndarray, q_b: np.ndarray) -> np.ndarray:
    """Angle (rad) of the rotation between two orientations, in [0, π]."""
    d = multiply(q_a, conjugate(q_b))
    return 2 * np.arctan2(np.linalg.norm(d[..., :3], axis=-1), np.abs(d[..., 3]))
