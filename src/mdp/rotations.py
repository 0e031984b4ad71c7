"""Batched rotation helpers in torch. Quaternions are (w, x, y, z), as in SAPIEN and ManiSkill.

Euler angles are intrinsic x→y→z (R = Rx(a)·Ry(b)·Rz(c)): the order of the hand's three revolute
joints per MANO joint, so joint angles and Euler angles are the same numbers.
"""

from __future__ import annotations

import torch

from src.mdp.tracing import graph_mode


def mat_mul(a: torch.Tensor, b: torch.Tensor) -> torch.Tensor:
    """(..., 3, 3) · (..., 3, 3) -> (..., 3, 3), batch dims broadcast.

    Written as one multiply and one sum rather than ``@``: for 3×3 blocks a batched matmul is
    mostly dispatch, and under ``torch.compile`` a matmul is an external kernel that splits the
    fused step math into many small kernels and buffers.
    """
    return (a.unsqueeze(-1) * b.unsqueeze(-3)).sum(-2)


def mat_vec(r: torch.Tensor, v: torch.Tensor) -> torch.Tensor:
    """R v: (..., 3, 3), (..., 3) -> (..., 3), batch dims broadcast."""
    return (r * v.unsqueeze(-2)).sum(-1)


def vec_mat(v: torch.Tensor, r: torch.Tensor) -> torch.Tensor:
    """Row vectors times R, i.e. Rᵀ v: (..., 3), (..., 3, 3) -> (..., 3), batch dims broadcast."""
    return (v.unsqueeze(-1) * r).sum(-2)


def quat_to_matrix(q: torch.Tensor) -> torch.Tensor:
    """(..., 4) wxyz -> (..., 3, 3)."""
    q = q / q.norm(dim=-1, keepdim=True).clamp_min(1e-12)
    w, x, y, z = q.unbind(-1)
    return torch.stack(
        (
            1 - 2 * (y * y + z * z),
            2 * (x * y - w * z),
            2 * (x * z + w * y),
            2 * (x * y + w * z),
            1 - 2 * (x * x + z * z),
            2 * (y * z - w * x),
            2 * (x * z - w * y),
            2 * (y * z + w * x),
            1 - 2 * (x * x + y * y),
        ),
        dim=-1,
    ).reshape(q.shape[:-1] + (3, 3))


def matrix_to_quat(m: torch.Tensor) -> torch.Tensor:
    """(..., 3, 3) -> (..., 4) wxyz with w >= 0 (Shepperd's method, branch-free via argmax)."""
    m00, m11, m22 = m[..., 0, 0], m[..., 1, 1], m[..., 2, 2]
    candidates = torch.stack(
        (
            torch.stack(
                (
                    1 + m00 + m11 + m22,
                    m[..., 2, 1] - m[..., 1, 2],
                    m[..., 0, 2] - m[..., 2, 0],
                    m[..., 1, 0] - m[..., 0, 1],
                ),
                -1,
            ),
            torch.stack(
                (
                    m[..., 2, 1] - m[..., 1, 2],
                    1 + m00 - m11 - m22,
                    m[..., 1, 0] + m[..., 0, 1],
                    m[..., 0, 2] + m[..., 2, 0],
                ),
                -1,
            ),
            torch.stack(
                (
                    m[..., 0, 2] - m[..., 2, 0],
                    m[..., 1, 0] + m[..., 0, 1],
                    1 - m00 + m11 - m22,
                    m[..., 2, 1] + m[..., 1, 2],
                ),
                -1,
            ),
            torch.stack(
                (
                    m[..., 1, 0] - m[..., 0, 1],
                    m[..., 0, 2] + m[..., 2, 0],
                    m[..., 2, 1] + m[..., 1, 2],
                    1 - m00 - m11 + m22,
                ),
                -1,
            ),
        ),
        dim=-2,
    )
    diag = torch.stack((m00 + m11 + m22, m00, m11, m22), -1)
    best = diag.argmax(-1, keepdim=True)
    q = torch.gather(candidates, -2, best[..., None].expand(best.shape[:-1] + (1, 4))).squeeze(-2)
    q = q / q.norm(dim=-1, keepdim=True)
    return torch.where(q[..., :1] < 0, -q, q)


def quat_mul(a: torch.Tensor, b: torch.Tensor) -> torch.Tensor:
    aw, ax, ay, az = a.unbind(-1)
    bw, bx, by, bz = b.unbind(-1)
    return torch.stack(
        (
            aw * bw - ax * bx - ay * by - az * bz,
            aw * bx + ax * bw + ay * bz - az * by,
            aw * by - ax * bz + ay * bw + az * bx,
            aw * bz + ax * by - ay * bx + az * bw,
        ),
        -1,
    )


def quat_conj(q: torch.Tensor) -> torch.Tensor:
    return q * torch.tensor([1.0, -1.0, -1.0, -1.0], dtype=q.dtype, device=q.device)


def quat_apply(q: torch.Tensor, v: torch.Tensor) -> torch.Tensor:
    """Rotate vectors v (..., 3) by quaternions q (..., 4)."""
    return (quat_to_matrix(q) @ v.unsqueeze(-1)).squeeze(-1)


def axis_rotation(axis: int, angle: torch.Tensor) -> torch.Tensor:
    """Rotation matrices (..., 3, 3) about the x (0), y (1) or z (2) axis."""
    c, s = torch.cos(angle), torch.sin(angle)
    one, zero = torch.ones_like(angle), torch.zeros_like(angle)
    if axis == 0:
        rows = (one, zero, zero, zero, c, -s, zero, s, c)
    elif axis == 1:
        rows = (c, zero, s, zero, one, zero, -s, zero, c)
    else:
        rows = (c, -s, zero, s, c, zero, zero, zero, one)
    return torch.stack(rows, -1).reshape(angle.shape + (3, 3))


def euler_xyz_to_matrix(e: torch.Tensor) -> torch.Tensor:
    """(..., 3) intrinsic xyz -> (..., 3, 3), the closed form of Rx(a)·Ry(b)·Rz(c)."""
    ca, cb, cc = torch.cos(e).unbind(-1)
    sa, sb, sc = torch.sin(e).unbind(-1)
    return torch.stack(
        (
            cb * cc,
            -cb * sc,
            sb,
            ca * sc + sa * sb * cc,
            ca * cc - sa * sb * sc,
            -sa * cb,
            sa * sc - ca * sb * cc,
            sa * cc + ca * sb * sc,
            ca * cb,
        ),
        -1,
    ).reshape(e.shape[:-1] + (3, 3))


def matrix_to_euler_xyz(m: torch.Tensor) -> torch.Tensor:
    """(..., 3, 3) -> (..., 3) intrinsic xyz, with the middle angle in [-pi/2, pi/2]."""
    b = torch.asin(m[..., 0, 2].clamp(-1.0, 1.0))
    a = torch.atan2(-m[..., 1, 2], m[..., 2, 2])
    c = torch.atan2(-m[..., 0, 1], m[..., 0, 0])
    return torch.stack((a, b, c), -1)


def matrix_to_rotvec(m: torch.Tensor) -> torch.Tensor:
    """(..., 3, 3) -> (..., 3) axis * angle, angle in [0, pi].

    The log map from the skew part is cheap and exact away from pi; near pi (where the skew part
    vanishes) the quaternion route is used instead.
    """
    cos = ((m.diagonal(dim1=-2, dim2=-1).sum(-1) - 1) / 2).clamp(-1.0, 1.0)
    near_pi = cos < -0.99
    # Eager: the cheap path unless some rotation is near pi. Traced (src.mdp.tracing): no
    # data-dependent branch, so both are computed and selected per element.
    if not graph_mode() and bool(near_pi.any()):
        return _matrix_to_rotvec_quat(m)
    angle = torch.acos(cos)
    skew = torch.stack((m[..., 2, 1] - m[..., 1, 2], m[..., 0, 2] - m[..., 2, 0], m[..., 1, 0] - m[..., 0, 1]), -1)
    sin = torch.sin(angle)
    scale = torch.where(sin > 1e-6, angle / (2 * sin).clamp_min(1e-12), 0.5 + angle.square() / 12)
    log_map = skew * scale.unsqueeze(-1)
    if graph_mode():
        return torch.where(near_pi.unsqueeze(-1), _matrix_to_rotvec_quat(m), log_map)
    return log_map


def rotvec_to_matrix(v: torch.Tensor) -> torch.Tensor:
    """(..., 3) axis * angle -> (..., 3, 3), Rodrigues' formula (series near 0)."""
    angle = v.norm(dim=-1, keepdim=True)
    small = angle < 1e-6
    a2 = angle.square()
    # sin(a)/a and (1 - cos a)/a² without dividing by a vanishing angle.
    s = torch.where(small, 1 - a2 / 6, torch.sin(angle) / angle.clamp_min(1e-12))
    c = torch.where(small, 0.5 - a2 / 24, (1 - torch.cos(angle)) / a2.clamp_min(1e-24))
    x, y, z = v.unbind(-1)
    zero = torch.zeros_like(x)
    k = torch.stack((zero, -z, y, z, zero, -x, -y, x, zero), -1).reshape(v.shape[:-1] + (3, 3))
    eye = torch.eye(3, dtype=v.dtype, device=v.device).expand(k.shape)
    return eye + s[..., None] * k + c[..., None] * mat_mul(k, k)


def _matrix_to_rotvec_quat(m: torch.Tensor) -> torch.Tensor:
    q = matrix_to_quat(m)
    sin_half = q[..., 1:].norm(dim=-1, keepdim=True)
    angle = 2 * torch.atan2(sin_half, q[..., :1])
    scale = torch.where(sin_half > 1e-8, angle / sin_half.clamp_min(1e-12), torch.full_like(angle, 2.0))
    return q[..., 1:] * scale


def geodesic_angle(ra: torch.Tensor, rb: torch.Tensor) -> torch.Tensor:
    """Angle (rad) of the rotation between matrices ra and rb, (..., 3, 3) -> (...)."""
    rel = ra.transpose(-1, -2) @ rb
    cos = ((rel.diagonal(dim1=-2, dim2=-1).sum(-1) - 1) / 2).clamp(-1.0, 1.0)
    return torch.acos(cos)
