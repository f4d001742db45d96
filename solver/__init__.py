"""graspforce solver: contact-force analysis (Zhang & Gruver four-subspace decomposition) and optimization.

Pure numerics (numpy, scipy, Clarabel, qpsolvers, cvxpy); no web types.
"""

from .contacts import Contact, ContactModel
from .errors import GraspError, InvalidGraspError, InvalidOptionsError, SolverFailureError, SolverNotFoundError
from .grasp import Grasp
from .hand_jacobian import Finger, Joint, JointType
from .subspaces import Analysis, Components, GraspType, analyze

__all__ = [
    "Analysis", "Components", "Contact", "ContactModel", "Finger", "Grasp", "GraspError", "GraspType",
    "InvalidGraspError", "InvalidOptionsError", "Joint", "JointType", "SolverFailureError", "SolverNotFoundError",
    "analyze",
]
