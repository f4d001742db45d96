# cython: language_level=3, boundscheck=False, wraparound=False, cdivision=True, initializedcheck=False
"""The geometry of grasps, compiled: contact frames (contacts.contact_frames), unit joint axes (grasp._unit_axes),
joint twists (hand_jacobian.joint_twists) and the grasp matrix (grasp_matrix.grasp_matrix), for a grasp alone and
for a stack of grasps of one structure (solver.grasp_stack) by the same loops.

Each is a few dozen floating-point operations a contact or a joint. Written on Python floats they cost 7-14 us a
grasp, and as numpy passes more (about 2 us a call on 3-vectors); here each takes well under a microsecond. The
operations are the definitions' in numpy's order (dot products summed as numpy's einsum sums them: from 0.0, then
terms 0, 2, 1), and no floating-point contraction is compiled (pyproject.toml's extra-compile-args:
-ffp-contract=off), so every result is the same to the last bit, signed zeros included, as numpy's statement of the
same operations (tests/solver/test_grasp_kernels.py keeps it). A stack and a grasp alone take the same loops, so
they get the same bits by construction.

Inputs are C-contiguous float64 arrays (the callers convert them); errors come back as codes for the callers to
raise, in the order the definitions' checks find them (every normal before any direction).
"""

from libc.math cimport fabs, isfinite, sqrt

#: contact_frames' answers: every frame written, or the first contact whose normal, or direction, fails
FRAMES_OK = 0
FRAMES_BAD_NORMAL = 1
FRAMES_BAD_DIRECTION = 2
FRAMES_PARALLEL = 3


cdef inline double _dot3(double a0, double a1, double a2, double b0, double b1, double b2) noexcept nogil:
    """a . b summed as numpy's einsum sums a 3-vector's products: from 0.0 (a sum of negative zeros is +0.0), then
    terms 0, 2, 1."""
    return ((0.0 + a0 * b0) + a2 * b2) + a1 * b1


def contact_frames(const double[:, ::1] normals, const double[:, ::1] directions,
                   const unsigned char[::1] has_direction, double[:, :, ::1] frames, double min_norm,
                   double min_sine):
    """Rows n, t1, t2 of each contact's frame into ``frames`` (k, 3, 3) (contacts.contact_frames' loop); (code,
    contact): FRAMES_OK, or the first bad normal (every normal is checked before any direction), or the first bad
    or parallel direction. Where no direction is given, t1 comes from the world axis least aligned with n (the
    first one on a tie)."""
    cdef Py_ssize_t k = normals.shape[0], i, j, weakest
    cdef double n0, n1, n2, d0, d1, d2, p0, p1, p2, u0, u1, u2, norm, along, sine, least
    for i in range(k):
        n0, n1, n2 = normals[i, 0], normals[i, 1], normals[i, 2]
        norm = sqrt(_dot3(n0, n1, n2, n0, n1, n2))
        if not (norm >= min_norm and isfinite(norm)):  # NaN fails the first test
            return FRAMES_BAD_NORMAL, i
        frames[i, 0, 0], frames[i, 0, 1], frames[i, 0, 2] = n0 / norm, n1 / norm, n2 / norm
    for i in range(k):
        n0, n1, n2 = frames[i, 0, 0], frames[i, 0, 1], frames[i, 0, 2]
        if has_direction[i]:
            d0, d1, d2 = directions[i, 0], directions[i, 1], directions[i, 2]
        else:
            weakest, least = 0, fabs(n0)
            for j in range(1, 3):
                if fabs(frames[i, 0, j]) < least:
                    weakest, least = j, fabs(frames[i, 0, j])
            d0, d1, d2 = (1.0 if weakest == 0 else 0.0), (1.0 if weakest == 1 else 0.0), \
                (1.0 if weakest == 2 else 0.0)
        norm = sqrt(_dot3(d0, d1, d2, d0, d1, d2))
        if not (norm >= min_norm and isfinite(norm)):
            return FRAMES_BAD_DIRECTION, i
        d0, d1, d2 = d0 / norm, d1 / norm, d2 / norm
        along = _dot3(d0, d1, d2, n0, n1, n2)
        p0, p1, p2 = d0 - along * n0, d1 - along * n1, d2 - along * n2  # d projected on the tangent plane
        sine = sqrt(_dot3(p0, p1, p2, p0, p1, p2))
        if not sine >= min_sine:
            return FRAMES_PARALLEL, i
        u0, u1, u2 = p0 / sine, p1 / sine, p2 / sine
        frames[i, 1, 0], frames[i, 1, 1], frames[i, 1, 2] = u0, u1, u2
        frames[i, 2, 0] = n1 * u2 - n2 * u1
        frames[i, 2, 1] = n2 * u0 - n0 * u2
        frames[i, 2, 2] = n0 * u1 - n1 * u0
    return FRAMES_OK, -1


def unit_axes(const double[:, ::1] axes, double[:, ::1] units):
    """axes / |axes| into ``units`` (m, 3) (grasp._unit_axes' loop); -1, or the first joint whose axis is zero or not
    finite."""
    cdef Py_ssize_t m = axes.shape[0], i
    cdef double a0, a1, a2, norm
    for i in range(m):
        a0, a1, a2 = axes[i, 0], axes[i, 1], axes[i, 2]
        norm = sqrt(_dot3(a0, a1, a2, a0, a1, a2))
        if not (norm > 0 and isfinite(norm)):
            return i
        units[i, 0], units[i, 1], units[i, 2] = a0 / norm, a1 / norm, a2 / norm
    return -1


cdef void _twists(const double[:, ::1] axes, const double[:, ::1] points, const unsigned char[::1] prismatic,
                  const double[::1] origin, double[:, ::1] twists) noexcept:
    """T (6, m) of one grasp into ``twists``: [a x (o - q); a] for a revolute joint of unit axis a through q, [a; 0]
    for a prismatic one; o the object origin."""
    cdef Py_ssize_t m = axes.shape[0], j
    cdef double a0, a1, a2, b0, b1, b2
    cdef double o0 = origin[0], o1 = origin[1], o2 = origin[2]
    for j in range(m):
        a0, a1, a2 = axes[j, 0], axes[j, 1], axes[j, 2]
        if prismatic[j]:
            twists[0, j], twists[1, j], twists[2, j] = a0, a1, a2
            twists[3, j] = twists[4, j] = twists[5, j] = 0.0
        else:
            b0, b1, b2 = o0 - points[j, 0], o1 - points[j, 1], o2 - points[j, 2]
            twists[0, j] = a1 * b2 - a2 * b1
            twists[1, j] = a2 * b0 - a0 * b2
            twists[2, j] = a0 * b1 - a1 * b0
            twists[3, j], twists[4, j], twists[5, j] = a0, a1, a2


def joint_twists(const double[:, ::1] axes, const double[:, ::1] points, const unsigned char[::1] prismatic,
                 const double[::1] origin, double[:, ::1] twists):
    """T (6, m) into ``twists`` (hand_jacobian.joint_twists); axes, points (m, 3), origin (3,)."""
    _twists(axes, points, prismatic, origin, twists)


def joint_twists_stack(const double[:, :, ::1] axes, const double[:, :, ::1] points,
                       const unsigned char[::1] prismatic, const double[:, ::1] origins, double[:, :, ::1] twists):
    """joint_twists of each grasp b of a stack into ``twists[b]`` (solver.grasp_stack), by the same loop: axes,
    points (B, m, 3), origins (B, 3)."""
    cdef Py_ssize_t g
    for g in range(axes.shape[0]):
        _twists(axes[g], points[g], prismatic, origins[g], twists[g])


cdef void _grasp_matrix(const double[::1] origin, const double[:, ::1] positions, const double[:, :, ::1] frames,
                        const Py_ssize_t[::1] component_contact, const Py_ssize_t[::1] component_axis,
                        const unsigned char[::1] moment, double[:, ::1] W) noexcept:
    """W (6, n) of one grasp into ``W``: [d; (p - o) x d] for a force component along the frame axis d of a contact
    at p, [0; e] for a moment component about e."""
    cdef Py_ssize_t n = component_contact.shape[0], c, i, axis
    cdef double d0, d1, d2, r0, r1, r2
    cdef double o0 = origin[0], o1 = origin[1], o2 = origin[2]
    for c in range(n):
        i, axis = component_contact[c], component_axis[c]
        d0, d1, d2 = frames[i, axis, 0], frames[i, axis, 1], frames[i, axis, 2]
        if moment[c]:
            W[0, c] = W[1, c] = W[2, c] = 0.0
            W[3, c], W[4, c], W[5, c] = d0, d1, d2
        else:
            r0, r1, r2 = positions[i, 0] - o0, positions[i, 1] - o1, positions[i, 2] - o2
            W[0, c], W[1, c], W[2, c] = d0, d1, d2
            W[3, c] = r1 * d2 - r2 * d1
            W[4, c] = r2 * d0 - r0 * d2
            W[5, c] = r0 * d1 - r1 * d0


def grasp_matrix(const double[::1] origin, const double[:, ::1] positions, const double[:, :, ::1] frames,
                 const Py_ssize_t[::1] component_contact, const Py_ssize_t[::1] component_axis,
                 const unsigned char[::1] moment, double[:, ::1] W):
    """W (6, n) into ``W`` (grasp_matrix.grasp_matrix); positions (k, 3), frames (k, 3, 3), origin (3,)."""
    _grasp_matrix(origin, positions, frames, component_contact, component_axis, moment, W)


def grasp_matrix_stack(const double[:, ::1] origins, const double[:, :, ::1] positions,
                       const double[:, :, :, ::1] frames, const Py_ssize_t[::1] component_contact,
                       const Py_ssize_t[::1] component_axis, const unsigned char[::1] moment, double[:, :, ::1] W):
    """grasp_matrix of each grasp b of a stack into ``W[b]`` (solver.grasp_stack), by the same loop: origins (B, 3),
    positions (B, k, 3), frames (B, k, 3, 3)."""
    cdef Py_ssize_t g
    for g in range(positions.shape[0]):
        _grasp_matrix(origins[g], positions[g], frames[g], component_contact, component_axis, moment, W[g])
