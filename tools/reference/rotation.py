# SPDX-License-Identifier: MIT
"""The authors' action post-processing (configs.md §1.2–§1.5, §2), re-typed in torch from
that spec (the formulas of their copy of pytorch3d's transforms; not the authors' code): 6-D →
matrix → quaternion → axis-angle, final_postprocess_actions on [pos 3 | 6-D | gripper] rows,
temporal aggregation of network rows in float64 followed by that conversion, and eecf's
hand-frame → world-frame step."""
import numpy as np
import torch


def rotation_6d_to_matrix(d6):
    """[..., 6] → [..., 3, 3]: rows b1, b2, b3 (Gram–Schmidt of a1 then a2, F.normalize clamps)."""
    a1, a2 = d6[..., :3], d6[..., 3:]
    b1 = torch.nn.functional.normalize(a1, dim=-1)
    b2 = a2 - (b1 * a2).sum(-1, keepdim=True) * b1
    b2 = torch.nn.functional.normalize(b2, dim=-1)
    b3 = torch.cross(b1, b2, dim=-1)
    return torch.stack((b1, b2, b3), dim=-2)


def _sqrt_positive_part(x):
    ret = torch.zeros_like(x)
    positive = x > 0
    ret[positive] = torch.sqrt(x[positive])
    return ret


def matrix_to_quaternion(m):
    """[..., 3, 3] → [..., 4] (w, x, y, z), the largest candidate, w made non-negative (§1.4)."""
    batch = m.shape[:-2]
    m00, m01, m02, m10, m11, m12, m20, m21, m22 = torch.unbind(m.reshape(batch + (9,)), dim=-1)
    q_abs = _sqrt_positive_part(torch.stack([1.0 + m00 + m11 + m22, 1.0 + m00 - m11 - m22,
                                             1.0 - m00 + m11 - m22, 1.0 - m00 - m11 + m22], dim=-1))
    cand = torch.stack([
        torch.stack([q_abs[..., 0] ** 2, m21 - m12, m02 - m20, m10 - m01], dim=-1),
        torch.stack([m21 - m12, q_abs[..., 1] ** 2, m10 + m01, m02 + m20], dim=-1),
        torch.stack([m02 - m20, m10 + m01, q_abs[..., 2] ** 2, m12 + m21], dim=-1),
        torch.stack([m10 - m01, m20 + m02, m21 + m12, q_abs[..., 3] ** 2], dim=-1)], dim=-2)
    flr = torch.tensor(0.1).to(dtype=q_abs.dtype)
    cand = cand / (2.0 * q_abs[..., None].max(flr))
    best = q_abs.argmax(dim=-1)
    q = torch.gather(cand, -2, best[..., None, None].expand(batch + (1, 4)))[..., 0, :]
    return torch.where(q[..., 0:1] < 0, -q, q)


def quaternion_to_axis_angle(q):
    """[..., 4] → [..., 3]: v / (0.5·sinc(h/π)), h = atan2(|v|, w) (§1.5)."""
    v = q[..., 1:]
    n = torch.norm(v, p=2, dim=-1, keepdim=True)
    h = torch.atan2(n, q[..., :1])
    return v / (0.5 * torch.sinc(h / torch.pi))


def final_postprocess(rows):
    """[..., A_net] rows [pos 3 | 6-D | gripper] → [..., A_net − 3] with axis-angle, in rows' dtype."""
    aa = quaternion_to_axis_angle(matrix_to_quaternion(rotation_6d_to_matrix(rows[..., 3:9])))
    return torch.cat([rows[..., :3], aa, rows[..., 9:]], dim=-1)


def eecf_postprocess(rows, hand_mat, absolute):
    """configs.md §2: rows [C, A_net] (float32, un-normalised) into the world frame with hand_mat
    (T_world_hand [4, 4], float32): delta rows rotate only the position; absolute rows become
    hand_mat · [R(6-D), p; 0, 1], then p and the first two rows of its rotation."""
    rows = torch.as_tensor(rows).clone()
    H = torch.as_tensor(hand_mat)
    if not absolute:
        rows[:, :3] = torch.einsum("ij,cj->ci", H[:3, :3], rows[:, :3])
        return rows
    T = torch.zeros(rows.shape[0], 4, 4, dtype=rows.dtype)
    T[:, :3, :3] = rotation_6d_to_matrix(rows[:, 3:9])
    T[:, :3, 3] = rows[:, :3]
    T[:, 3, 3] = 1
    Tw = H[None] @ T
    rows[:, :3] = Tw[:, :3, 3]
    rows[:, 3:9] = Tw[:, :2, :3].reshape(-1, 6)
    return rows


def aggregate_then_convert(chunks):
    """The actions successive get_action calls after a reset emit for network chunks [T, C, A_net]
    (float32, un-normalised): per step the float64 mean of every still-valid prediction (§1.2
    step 4, a plain mean over min(calls, C) rows), converted in float64, then cast to float32."""
    chunks = np.asarray(chunks, np.float64)
    T, C, _ = chunks.shape
    out = []
    for t in range(T):
        k = min(t + 1, C)
        mean = sum(chunks[t - i][i] for i in range(k)) / k
        out.append(final_postprocess(torch.from_numpy(mean)).numpy().astype(np.float32))
    return np.stack(out)


def rotation_angle_between(r1, r2):
    """Angles (radians, float64) between the rotations of axis-angle vectors r1 and r2 [..., 3]."""
    def mat(r):
        r = np.asarray(r, np.float64)
        th = np.linalg.norm(r, axis=-1, keepdims=True)
        k = np.where(th > 0, r / np.where(th > 0, th, 1), 0)
        K = np.zeros(r.shape[:-1] + (3, 3))
        K[..., 0, 1], K[..., 0, 2], K[..., 1, 2] = -k[..., 2], k[..., 1], -k[..., 0]
        K = K - np.swapaxes(K, -1, -2)
        th = th[..., None]
        return np.eye(3) + np.sin(th) * K + (1 - np.cos(th)) * (K @ K)
    R = np.swapaxes(mat(r1), -1, -2) @ mat(r2)
    c = np.clip((np.trace(R, axis1=-2, axis2=-1) - 1) / 2, -1, 1)
    return np.arccos(c)
