"""Arm kinematics of Mihelj 2006 with the corrections of docs/method.md.

Joint angles theta1..theta7 (rad): shoulder zxz (1-3), elbow (4, 0 = right angle, pi/2 = full
extension), wrist zxz (5-7). Shoulder centre at the origin of the base frame, z up.
"""
import numpy as np

from . import quat as Q

TWO_PI = 2.0 * np.pi


def zxz_to_quat(angles):
    """T(lambda) of eq 11 = qz(l1) * qx(l2) * qz(l3); angles of shape (..., 3)."""
    a = np.asarray(angles, dtype=float)
    return Q.multiply(Q.multiply(Q.qz(a[..., 0]), Q.qx(a[..., 1])), Q.qz(a[..., 2]))


def _nearest(angle, reference):
    return angle + TWO_PI * np.round((reference - angle) / TWO_PI)


def zxz_from_quat(q, previous=None, gimbal_epsilon=1e-4):
    """Inverse of T for one unit quaternion.

    Without `previous`, the default branch lambda2 in [0, pi]. With it, the branch
    (l1, l2, l3) or (l1 + pi, -l2, l3 + pi), each angle shifted by multiples of 2 pi, closest
    to previous (as firmware/euler_zxz.c).
    At gimbal lock (sin of half of l2, or its cosine, below gimbal_epsilon) l1 is held at its
    previous value (0 without one) and only the defined sum or difference is solved.
    Returns (angles, gimbal) where gimbal is True at lock.
    """
    q0, q1, q2, q3 = (float(c) for c in q)
    s = np.hypot(q1, q2)          # |sin(l2/2)|
    c = np.hypot(q0, q3)          # |cos(l2/2)|
    l2 = 2.0 * np.arctan2(s, c)
    held = 0.0 if previous is None else float(previous[0])
    if s < gimbal_epsilon:
        total = 2.0 * np.arctan2(q3, q0)
        l1 = held
        l3 = total - l1
        gimbal = True
    elif c < gimbal_epsilon:
        difference = 2.0 * np.arctan2(q2, q1)
        l1 = held
        l3 = l1 - difference
        gimbal = True
    else:
        total = 2.0 * np.arctan2(q3, q0)
        difference = 2.0 * np.arctan2(q2, q1)
        l1 = 0.5 * (total + difference)
        l3 = 0.5 * (total - difference)
        gimbal = False
    candidates = [np.array([l1, l2, l3])]
    if not gimbal:
        candidates.append(np.array([l1 + np.pi, -l2, l3 + np.pi]))
    if previous is None:
        best = candidates[0]
        best = np.array([_nearest(best[0], 0.0), best[1], _nearest(best[2], 0.0)])
        return best, gimbal
    prev = np.asarray(previous, dtype=float)
    best, best_distance = None, np.inf
    for cand in candidates:
        # l2 too: past pi the continuous solution is l2 = pi + d, i.e. -(pi - d) + 2 pi.
        cand = np.array([_nearest(cand[0], prev[0]), _nearest(cand[1], prev[1]),
                         _nearest(cand[2], prev[2])])
        distance = float(np.sum((cand - prev) ** 2))
        if distance < best_distance:
            best, best_distance = cand, distance
    return best, gimbal


def elbow_quat(theta4):
    """Q_e = T([pi/2, theta4, -pi/2]) = qy(theta4) (eq 40)."""
    return Q.qy(theta4)


def wrist_in_upper_arm(theta4, upper_arm, forearm):
    """w0' of eq 13: the wrist in upper-arm coordinates."""
    theta4 = np.asarray(theta4, dtype=float)
    return np.stack([forearm * np.cos(theta4), np.zeros_like(theta4),
                     -upper_arm - forearm * np.sin(theta4)], axis=-1)


def elbow_sine_from_wrist(wrist, upper_arm, forearm):
    """sin(theta4) by eq 12, unclipped, and whether the wrist is out of reach."""
    r2 = np.sum(np.asarray(wrist, dtype=float) ** 2, axis=-1)
    s = (r2 - upper_arm ** 2 - forearm ** 2) / (2.0 * upper_arm * forearm)
    return s, np.abs(s) > 1.0


def forward(theta, upper_arm, forearm):
    """Forward kinematics (eqs 1-3) for angles of shape (..., 7).

    Returns Q_s, Q_e, Q_w, Q_H = Q_s * Q_e * Q_w, the elbow and the wrist position.
    """
    theta = np.asarray(theta, dtype=float)
    qs = zxz_to_quat(theta[..., 0:3])
    qe = elbow_quat(theta[..., 3])
    qw = zxz_to_quat(theta[..., 4:7])
    qh = Q.multiply(Q.multiply(qs, qe), qw)
    elbow = Q.rotate(qs, np.broadcast_to([0.0, 0.0, -upper_arm], theta.shape[:-1] + (3,)))
    wrist = Q.rotate(qs, wrist_in_upper_arm(theta[..., 3], upper_arm, forearm))
    return qs, qe, qw, qh, elbow, wrist
