"""The compliance model of a grasp: contact and joint stiffness, grasp stiffness, the response to a load.

Quantities (diagonal stiffnesses, one value per contact component or joint):

    K  (n x n)  contact stiffness [N/m force rows, N·m/rad moment rows];  C = K^-1
    Kq (m x m)  joint stiffness [N·m/rad revolute, N/m prismatic]; a rigid joint has Kq^-1 = 0
    Cq (m x m)  joint-side compliance: Kq^-1, plus S Kz^-1 S^T for the synergy stiffness Kz of a coupled hand
                (SynGrasp's SGgraspStiffness: Keq = (C + J Kq^-1 J^T + J S Kz^-1 S^T J^T)^-1; J the joint Jacobian)

A contact's elastic deformation is J dq - W^T du (finger motion minus object motion along the constraint
directions, du = object twist [m, rad] about the origin), so with the joints held at their references:

    Keq = (C + J Cq J^T)^-1               equivalent contact stiffness seen through the hand (n x n)
    df  = Keq (J dq_ref - W^T du),  W df + dw = 0
    Kg  = W Keq W^T                       grasp stiffness (6 x 6, symmetric PSD; invertible iff rank W = 6)
    du  = Kg^-1 dw                        object displacement under the load dw
    df  = -Keq W^T Kg^-1 dw = -W_Keq^R dw force response (the least elastic energy df^T Keq^-1 df with W df + dw = 0)

Sign check: an object moved towards a finger (du along -n at that contact) raises that contact's normal force.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from .errors import InvalidGraspError
from .subspaces import Analysis, Components


@dataclass(frozen=True)
class ComplianceSolution:
    """The compliance model evaluated for one load.

    grasp_stiffness: Kg (6, 6), mapping an object twist [m; rad] to a wrench [N; N·m];
    equivalent_stiffness: Keq (n, n); object_displacement: du (6,) [m, rad] or None when rank W < 6;
    load_response: df (n,) [N, N·m] or None; load_response_components: its split, or None; message: why a field is None.
    """

    grasp_stiffness: np.ndarray
    equivalent_stiffness: np.ndarray
    object_displacement: np.ndarray | None
    load_response: np.ndarray | None
    load_response_components: Components | None
    message: str = ""


def equivalent_stiffness(contact_compliance: np.ndarray, J: np.ndarray, joint_compliance: np.ndarray | None) -> np.ndarray:
    """Keq = (C + J Cq J^T)^-1 (n, n); ``contact_compliance`` the diagonal of C (n,) > 0, ``joint_compliance`` Cq as
    its diagonal (m,) or a full (m, m) PSD matrix, or None for rigid joints."""
    from scipy import linalg  # stiffness requests only: the other paths import no scipy

    M = np.diag(contact_compliance)
    if joint_compliance is not None and J.size:
        Cq = np.asarray(joint_compliance, dtype=float)
        M = M + (J * Cq[None, :]) @ J.T if Cq.ndim == 1 else M + J @ Cq @ J.T
    factor = linalg.cho_factor(M, lower=True, check_finite=False)
    Keq = linalg.cho_solve(factor, np.eye(M.shape[0]), check_finite=False)
    return 0.5 * (Keq + Keq.T)


def solve_compliance(analysis: Analysis, wrench: np.ndarray, joint_compliance: np.ndarray | None = None) -> ComplianceSolution:
    """The compliance model of ``analysis`` (whose metric must carry the contact stiffness) for load ``wrench``
    (6,) [N, N·m] about the object origin; ``joint_compliance``: Kq^-1, see :func:`equivalent_stiffness`. A coupled
    hand's synergy stiffness (Grasp.couplings.stiffness) adds S Kz^-1 S^T to it."""
    grasp = analysis.grasp
    C = analysis.metric.compliance
    if C is None:
        raise InvalidGraspError("the compliance model needs every contact's stiffness", field="contacts")
    W, J = grasp.W, grasp.J
    synergy = None if grasp.couplings is None else grasp.couplings.synergy_compliance()
    if synergy is not None:  # Cq = Kq^-1 + S Kz^-1 S^T
        joint = np.zeros(grasp.m) if joint_compliance is None else np.asarray(joint_compliance, dtype=float)
        joint_compliance = synergy + (np.diag(joint) if joint.ndim == 1 else joint)
    Keq = equivalent_stiffness(C, J, joint_compliance)
    Kg = W @ Keq @ W.T
    Kg = 0.5 * (Kg + Kg.T)
    if analysis.rank_W < 6:
        return ComplianceSolution(Kg, Keq, None, None, None,
                                  message=f"rank W = {analysis.rank_W} < 6: the grasp stiffness is singular, so the "
                                          "object is not held against every load (no displacement or force response)")
    w = np.asarray(wrench, dtype=float)
    du = _solve_spd(Kg, w)
    df = -(Keq @ (W.T @ du))
    return ComplianceSolution(Kg, Keq, du, df, analysis.split(df))


def _solve_spd(K: np.ndarray, b: np.ndarray) -> np.ndarray:
    """K^-1 b for symmetric positive definite K, balanced first: Kg mixes [N/m] and [N·m/rad] blocks."""
    from scipy import linalg

    d = np.sqrt(np.abs(np.diag(K)))
    d[d == 0.0] = 1.0
    Kb = K / d[:, None] / d[None, :]
    try:
        factor = linalg.cho_factor(Kb, lower=True, check_finite=False)
        return linalg.cho_solve(factor, b / d, check_finite=False) / d
    except np.linalg.LinAlgError:  # numerically semidefinite although rank W = 6: a least-squares answer
        return np.linalg.lstsq(Kb, b / d, rcond=None)[0] / d
