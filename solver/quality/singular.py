"""Singular-value measures of W and of the hand-object velocity map (SynGrasp's manipulability indices).

    W_rho = diag(1, 1, 1, 1/rho, 1/rho, 1/rho) W diag(1 per force component, rho per moment component)
        min_singular_value = sigma_6, isotropy = sigma_6 / sigma_1, wrench_ellipsoid_volume = sigma_1 ... sigma_6
    (moment rows / rho compare moments with forces; the contact moments of soft, line and plane contacts are
    measured the same way, as forces at the lever rho, so the measures do not change with the length unit)
    HO = Gc^T J_S = (W W^T)^-1 W J_S   (6 x z)          joint (actuator) rates -> object twist [m/s; rad/s] per unit
         min_singular_value (distance from a singular configuration), uniformity sigma_max / sigma_min (None when
         sigma_min = 0), ellipsoid_volume sqrt(det(HO HO^T)) (0 when z < 6), in SI units; None when z = 0 or
         rank W < 6.
"""

from __future__ import annotations

import numpy as np


def grasp_matrix_measures(W: np.ndarray, torque_scale: float, moment_mask: np.ndarray) -> tuple[float, float, float]:
    """(min singular value, isotropy, ellipsoid volume) of W_rho (see the module docstring); moment_mask (n,) marks
    the moment components of f."""
    W_rho = W.copy()
    W_rho[:, moment_mask] *= torque_scale
    W_rho[3:] /= torque_scale
    s = np.linalg.svd(W_rho, compute_uv=False)
    s6 = np.zeros(6)
    s6[:min(6, s.size)] = s[:6]
    sigma_min = float(s6[5])
    isotropy = sigma_min / float(s6[0]) if s6[0] > 0 else 0.0
    return sigma_min, isotropy, float(np.prod(s6))


def manipulability(W: np.ndarray, J_act: np.ndarray, rank_W: int) -> dict | None:
    """SynGrasp's indices of HO = (W W^T)^-1 W J_S, or None when there is no joint or rank W < 6."""
    if J_act.shape[1] == 0 or rank_W < 6:
        return None
    HO = np.linalg.solve(W @ W.T, W @ J_act)
    s = np.linalg.svd(HO, compute_uv=False)
    sigma_min = float(s[5]) if s.size >= 6 else 0.0
    uniformity = float(s[0]) / sigma_min if sigma_min > 0 else None
    volume = float(np.prod(s[:6])) if s.size >= 6 else 0.0
    return {"min_singular_value": sigma_min, "uniformity": uniformity, "ellipsoid_volume": volume}
