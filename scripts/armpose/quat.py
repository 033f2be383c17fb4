"""Hamilton quaternions, scalar first, on numpy arrays of shape (..., 4).

Conventions (docs/method.md): R(p*q) = R(p) R(q); rotate(q, v) = R(q) v is the active
rotation q v q*, and rotate_inverse(q, v) = R(q)^T v is q* v q.
"""
import numpy as np


def multiply(p, q):
    p = np.asarray(p, dtype=float)
    q = np.asarray(q, dtype=float)
    p0, p1, p2, p3 = np.moveaxis(p, -1, 0)
    q0, q1, q2, q3 = np.moveaxis(q, -1, 0)
    return np.stack([
        p0 * q0 - p1 * q1 - p2 * q2 - p3 * q3,
        p0 * q1 + p1 * q0 + p2 * q3 - p3 * q2,
        p0 * q2 - p1 * q3 + p2 * q0 + p3 * q1,
        p0 * q3 + p1 * q2 - p2 * q1 + p3 * q0,
    ], axis=-1)


def conjugate(q):
    q = np.asarray(q, dtype=float)
    return q * np.array([1.0, -1.0, -1.0, -1.0])


def normalise(q):
    q = np.asarray(q, dtype=float)
    return q / np.linalg.norm(q, axis=-1, keepdims=True)


def about_axis(axis, angle):
    """Rotation by angle (rad) about a unit axis; angle may be an array."""
    angle = np.asarray(angle, dtype=float)
    half = 0.5 * angle[..., None]
    return np.concatenate([np.cos(half), np.sin(half) * np.asarray(axis, dtype=float)], axis=-1)


def qx(angle):
    return about_axis([1.0, 0.0, 0.0], angle)


def qy(angle):
    return about_axis([0.0, 1.0, 0.0], angle)


def qz(angle):
    return about_axis([0.0, 0.0, 1.0], angle)


def matrix(q):
    """R(q) for a unit quaternion."""
    q0, q1, q2, q3 = np.moveaxis(np.asarray(q, dtype=float), -1, 0)
    return np.stack([
        np.stack([1 - 2 * (q2 * q2 + q3 * q3), 2 * (q1 * q2 - q0 * q3), 2 * (q1 * q3 + q0 * q2)], -1),
        np.stack([2 * (q1 * q2 + q0 * q3), 1 - 2 * (q1 * q1 + q3 * q3), 2 * (q2 * q3 - q0 * q1)], -1),
        np.stack([2 * (q1 * q3 - q0 * q2), 2 * (q2 * q3 + q0 * q1), 1 - 2 * (q1 * q1 + q2 * q2)], -1),
    ], axis=-2)


def rotate(q, v):
    """R(q) v."""
    return np.einsum('...ij,...j->...i', matrix(q), np.asarray(v, dtype=float))


def rotate_inverse(q, v):
    """R(q)^T v."""
    return np.einsum('...ji,...j->...i', matrix(q), np.asarray(v, dtype=float))


def exp_rotation(rotation_vector):
    """Unit quaternion of the rotation vector (axis * angle)."""
    r = np.asarray(rotation_vector, dtype=float)
    angle = np.linalg.norm(r, axis=-1, keepdims=True)
    half = 0.5 * angle
    # sin(x/2)/x -> 1/2 as x -> 0, written so that it stays exact for tiny angles.
    scale = np.where(angle > 1e-12, np.sin(half) / np.where(angle > 1e-12, angle, 1.0), 0.5)
    return np.concatenate([np.cos(half), scale * r], axis=-1)


def angle_between(p, q):
    """Rotation angle (rad) from p to q, in [0, pi], for unit quaternions."""
    d = multiply(conjugate(p), q)
    return 2.0 * np.arctan2(np.linalg.norm(d[..., 1:], axis=-1), np.abs(d[..., 0]))


def left_matrix(q):
    """L(q) with q * p = L(q) p."""
    q0, q1, q2, q3 = q
    return np.array([[q0, -q1, -q2, -q3],
                     [q1, q0, -q3, q2],
                     [q2, q3, q0, -q1],
                     [q3, -q2, q1, q0]])


def right_matrix(q):
    """Rm(q) with p * q = Rm(q) p."""
    q0, q1, q2, q3 = q
    return np.array([[q0, -q1, -q2, -q3],
                     [q1, q0, q3, -q2],
                     [q2, -q3, q0, q1],
                     [q3, q2, -q1, q0]])


def log_rotation(q):
    """Rotation vector (axis * angle, angle in [0, pi]) of a unit quaternion; inverse of
    exp_rotation on either sign of the double cover."""
    q = np.asarray(q, dtype=float)
    q = np.where(q[..., :1] < 0.0, -q, q)
    sine = np.linalg.norm(q[..., 1:], axis=-1, keepdims=True)
    angle = 2.0 * np.arctan2(sine, q[..., :1])
    # angle / sin(angle / 2) -> 2 as the angle -> 0.
    scale = np.where(sine > 1e-12, angle / np.where(sine > 1e-12, sine, 1.0), 2.0)
    return scale * q[..., 1:]
