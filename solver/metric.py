"""The inner product of the contact-force space R^n: which forces count as "orthogonal".

f mixes forces [N] and moments [N·m], so orthogonal complements (Gamma_h1 = N(W) ⊖ Gamma_h2,
Gamma_p2 = N(J^T) ⊖ Gamma_h2, Gamma_p1 = (N(W) + N(J^T))^⊥), the split of a force and "fh2 held at its nominal
value" depend on the inner product

    <f, g> = f^T C g,      C = diag(c) (n x n), c > 0.

- Euclidean (the default, the paper's definition): C = I on the SI components. It does not depend on the
  object origin nor on a rigid motion of the scene.
- Compliance: C = K^-1, K the diagonal contact stiffness (one value per component, [N/m] for force rows,
  [N·m/rad] for moment rows). For x in Gamma_h2 every elastic increment df satisfies x^T C df = 0, so the
  C-projection of f on Gamma_h2 is the preload that neither the joints nor the load can change.

Computations use the factor R = C^(1/2) = diag(sqrt(c)): in the coordinates f' = R f the C inner product is the
plain dot product, so Euclidean algorithms (QR, SVD complements) apply unchanged there.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from .errors import InvalidGraspError
from .lazy import cached_property


class MetricKind:
    EUCLIDEAN = "euclidean"
    COMPLIANCE = "compliance"


@dataclass(frozen=True)
class Metric:
    """C = diag(compliance) (n,) [m/N force rows, rad/(N·m) moment rows], or the identity when ``compliance`` is None."""

    compliance: np.ndarray | None = None

    @classmethod
    def euclidean(cls) -> "Metric":
        return cls(None)

    @classmethod
    def from_stiffness(cls, stiffness: np.ndarray) -> "Metric":
        """C = K^-1 for the diagonal contact stiffness K (n,) > 0 [N/m, N·m/rad]."""
        k = np.asarray(stiffness, dtype=float)
        if k.ndim != 1 or not (k.size and math.isfinite(float(k.sum())) and float(k.min()) > 0.0):
            raise InvalidGraspError("stiffness values must be finite and > 0", field="contacts")
        return cls(1.0 / k)

    @property
    def kind(self) -> str:
        return MetricKind.EUCLIDEAN if self.compliance is None else MetricKind.COMPLIANCE

    @property
    def is_euclidean(self) -> bool:
        return self.compliance is None

    def stiffness(self, n: int) -> np.ndarray | None:
        """K's diagonal (n,), or None for the Euclidean metric (which is no stiffness model)."""
        if self.compliance is None:
            return None
        self._check(n)
        return 1.0 / self.compliance

    def sqrt(self, n: int) -> np.ndarray:
        """R = C^(1/2) as its diagonal (n,)."""
        if self.compliance is None:
            return np.ones(n)
        self._check(n)
        return self._sqrt

    @cached_property
    def _sqrt(self) -> np.ndarray:
        return np.sqrt(self.compliance)

    def inner(self, f: np.ndarray, g: np.ndarray) -> float:
        """<f, g> = f^T C g."""
        if self.compliance is None:
            return float(f @ g)
        return float(f @ (self.compliance * g))

    def _check(self, n: int) -> None:
        if self.compliance.shape != (n,):
            raise InvalidGraspError(f"the metric has {self.compliance.size} entries but the grasp has n = {n} "
                                    "components", field="contacts")
