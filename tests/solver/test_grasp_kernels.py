"""The compiled grasp geometry (solver._grasp_kernels): contact frames, unit joint axes, joint twists and W of a grasp
alone and of a stack, against numpy's statements of the same operations (the passes a stack took before them) to the
last bit, and against frames, twists and columns worked out by hand."""

from __future__ import annotations

import numpy as np
import pytest

from graspforce.solver import contacts
from graspforce.solver.contacts import MIN_VECTOR_NORM, PARALLEL_SINE_TOLERANCE, ContactModel, contact_frames
from graspforce.solver.errors import InvalidGraspError
from graspforce.solver.grasp import _unit_axes
from graspforce.solver.grasp_matrix import grasp_matrix
from graspforce.solver.hand_jacobian import joint_twists
from graspforce.solver.linalg import cross3
from graspforce.solver.structure import contact_structure

MODELS = ["point_frictionless", "point_friction", "soft_finger", "line", "plane"]


def _bitwise_equal(a: np.ndarray, b: np.ndarray) -> bool:
    """Same shape, same values, same signs of zero (NaN never occurs in these arrays)."""
    return a.shape == b.shape and np.array_equal(a, b) and np.array_equal(np.signbit(a), np.signbit(b))


def numpy_frames(normals: np.ndarray, directions: np.ndarray, has_direction: np.ndarray,
                 field: str = "contacts") -> np.ndarray:
    """contact_frames over all contacts at once, in numpy (the pass a stack took before the kernels); the same
    operations, in the same order, as the compiled per-contact loop, and the same error for the same input (every
    normal before any direction; per contact, its direction's length before its parallelism)."""
    k = normals.shape[0]
    norms = np.sqrt(np.einsum("ij,ij->i", normals, normals))
    bad = ~(norms >= MIN_VECTOR_NORM) | ~np.isfinite(norms)  # NaN fails the first test
    if bad.any():
        raise InvalidGraspError("must be a non-zero finite vector", field=f"{field}[{int(np.argmax(bad))}].normal")
    n = normals / norms[:, None]
    d = directions.copy()
    defaults = np.flatnonzero(~has_direction)
    if defaults.size:  # the world axis least aligned with n (the first one on a tie)
        d[defaults] = 0.0
        d[defaults, np.argmin(np.abs(n[defaults]), axis=1)] = 1.0
    with np.errstate(invalid="ignore", divide="ignore", over="ignore"):  # bad rows are reported below, not used
        d_norms = np.sqrt(np.einsum("ij,ij->i", d, d))
        d = d / d_norms[:, None]
        projected = d - np.einsum("ij,ij->i", d, n)[:, None] * n  # d projected on the tangent plane
        sines = np.sqrt(np.einsum("ij,ij->i", projected, projected))
        t1 = projected / sines[:, None]
    bad_direction = ~(d_norms >= MIN_VECTOR_NORM) | ~np.isfinite(d_norms)
    parallel = ~(sines >= PARALLEL_SINE_TOLERANCE)
    failing = bad_direction | parallel
    if failing.any():
        i = int(np.argmax(failing))
        if bad_direction[i]:
            raise InvalidGraspError("must be a non-zero finite vector", field=f"{field}[{i}].direction")
        raise InvalidGraspError("must not be parallel to the contact normal", field=f"{field}[{i}].direction")
    frames = np.empty((k, 3, 3))
    frames[:, 0] = n
    frames[:, 1] = t1
    frames[:, 2] = cross3(n, t1)
    return frames


def numpy_grasp_matrix(origin, positions, frames, structure) -> np.ndarray:
    """W in one numpy pass over the components: [d; (p - o) x d] for a force, [0; e] for a moment."""
    contact = structure.component_contact
    axes = frames[contact, structure.component_axis]
    W = np.empty((6, structure.n))
    W[:3] = axes.T
    W[3:] = cross3(positions[contact] - origin, axes).T
    moments = structure.moment_columns
    W[:3, moments] = 0.0
    W[3:, moments] = axes[moments].T
    return W


def numpy_unit_axes(axes) -> tuple[np.ndarray, int | None]:
    norms = np.sqrt(np.einsum("ij,ij->i", axes, axes))
    bad = ~(norms > 0) | ~np.isfinite(norms)
    if bad.any():
        return axes, int(np.flatnonzero(bad)[0])
    return axes / norms[:, None], None


def numpy_joint_twists(axes, points, prismatic, origin) -> np.ndarray:
    T = np.empty((6, axes.shape[0]))
    T[:3] = cross3(axes, origin - points).T
    T[3:] = axes.T
    T[:3, prismatic] = axes[prismatic].T
    T[3:, prismatic] = 0.0
    return T


def test_compiled_frames_are_the_numpy_pass_to_the_last_bit_with_the_same_errors():
    """The compiled loop against numpy's pass over all contacts: the same frames to the last bit, signed zeros
    included, and the same error for the same input."""

    def both(normals, directions, has):
        out = []
        for frames in (contacts.contact_frames, numpy_frames):
            try:
                out.append(frames(normals, directions, has))
            except InvalidGraspError as exc:
                out.append(str(exc))
        return out

    rng = np.random.default_rng(11)
    for trial in range(300):
        k = int(rng.integers(1, 60))
        normals = rng.normal(size=(k, 3)) * 10.0 ** rng.uniform(-2, 3, size=(k, 1))
        directions = rng.normal(size=(k, 3)) * 10.0 ** rng.uniform(-2, 2, size=(k, 1))
        has = rng.random(k) < 0.5
        if trial % 4 == 1:  # axis-aligned normals: ties for the default tangent axis
            normals = np.round(normals / np.abs(normals).max(axis=1, keepdims=True))
            normals[~normals.any(axis=1), 2] = 1.0
        if trial % 4 == 3:  # axis-aligned normals and directions with signed zeros (d . n a sum of -0.0 terms)
            normals = np.where(rng.random((k, 3)) < 0.6, np.copysign(0.0, rng.normal(size=(k, 3))),
                               np.sign(rng.normal(size=(k, 3))))
            normals[~normals.any(axis=1), 2] = -1.0
            directions = np.where(normals != 0.0, np.copysign(0.0, rng.normal(size=(k, 3))),
                                  rng.normal(size=(k, 3)))
            directions[~directions.any(axis=1)] = 1.0
        if trial % 5 == 2:  # broken contacts: a zero or NaN normal, a zero, infinite or parallel direction
            for i in rng.choice(k, size=min(k, 3), replace=False):
                kind = int(rng.integers(5))
                has[i] = kind >= 2
                if kind == 0:
                    normals[i] = 0.0
                elif kind == 1:
                    normals[i, 1] = np.nan
                elif kind == 2:
                    directions[i] = 0.0
                elif kind == 3:
                    directions[i, 0] = np.inf
                else:
                    directions[i] = -2.5 * normals[i]
        compiled, vectorized = both(normals, directions, has)
        if isinstance(compiled, str):
            assert compiled == vectorized
        else:
            assert not isinstance(vectorized, str), vectorized
            assert _bitwise_equal(compiled, vectorized)



def test_compiled_geometry_is_the_numpy_statement_to_the_last_bit():
    """W, the joint twists and the unit joint axes of a grasp alone come from the compiled loops: against the numpy
    statements above (a stack's operations) on random hands, moments, prismatic joints and bad axes."""

    rng = np.random.default_rng(17)
    for trial in range(200):
        k = int(rng.integers(1, 9))
        models = [MODELS[i] for i in rng.integers(0, len(MODELS), size=k)]
        structure = contact_structure(tuple((f"c{i}", ContactModel(mdl), 0.5, 0.01, 0.02, (0.01, 0.02))
                                            for i, mdl in enumerate(models)))
        positions = rng.normal(size=(k, 3)) * 10.0 ** rng.uniform(-3, 1)
        origin = rng.normal(size=3) * 0.1
        frames = contact_frames(rng.normal(size=(k, 3)), rng.normal(size=(k, 3)), rng.random(k) < 0.5)
        compiled = grasp_matrix(origin, positions, frames, structure)
        assert _bitwise_equal(compiled, numpy_grasp_matrix(origin, positions, frames, structure))
        assert compiled.flags.c_contiguous

        m = int(rng.integers(1, 12))
        axes = rng.normal(size=(m, 3)) * 10.0 ** rng.uniform(-2, 2, size=(m, 1))
        points = rng.normal(size=(m, 3)) * 0.1
        prismatic = rng.random(m) < 0.3
        if trial % 7 == 3:  # a zero or NaN axis: the same joint named either way
            axes[int(rng.integers(m)), :] = 0.0 if trial % 2 else np.nan
        (units, bad), (units_v, bad_v) = _unit_axes(axes), numpy_unit_axes(axes)
        assert bad == bad_v
        if bad is None:
            assert _bitwise_equal(units, units_v)
            compiled = joint_twists(units, points, prismatic, origin)
            assert _bitwise_equal(compiled, numpy_joint_twists(units, points, prismatic, origin))
            assert compiled.flags.c_contiguous


def test_a_frame_twist_and_columns_worked_out_by_hand():
    """n = (0, 0, 2) with direction (1, 1, 5): t1 = (1, 1, 0)/sqrt 2, t2 = n x t1 = (-1, 1, 0)/sqrt 2; a default
    direction for n = (3, -4, 0)/5 is z, the least aligned axis (t2 = n x z = (-4, -3, 0)/5)."""
    frames = contact_frames(np.array([[0.0, 0.0, 2.0], [3.0, -4.0, 0.0]]), np.array([[1.0, 1.0, 5.0], [0.0, 0.0, 0.0]]),
                            np.array([True, False]))
    r = 1 / np.sqrt(2)
    np.testing.assert_allclose(frames[0], [[0, 0, 1], [r, r, 0], [-r, r, 0]], atol=1e-15)
    np.testing.assert_allclose(frames[1], [[0.6, -0.8, 0], [0, 0, 1], [-0.8, -0.6, 0]], atol=1e-15)
    # a soft finger at p = (1, 2, 3) about o = (1, 0, 0), frame the identity: columns [d; (p - o) x d], then [0; n]
    structure = contact_structure((("c0", ContactModel("soft_finger"), 0.5, 0.01, 0.0, None),))
    W = grasp_matrix(np.array([1.0, 0.0, 0.0]), np.array([[1.0, 2.0, 3.0]]), np.eye(3)[None], structure)
    np.testing.assert_array_equal(W, [[1, 0, 0, 0], [0, 1, 0, 0], [0, 0, 1, 0],
                                      [0, -3, 2, 1], [3, 0, 0, 0], [-2, 0, 0, 0]])
    # a revolute joint about z through q = (1, 0, 0), referred to o = 0: v_o = a x (o - q) = (0, -1, 0); a prismatic
    # joint along x: [a; 0]
    T = joint_twists(np.array([[0.0, 0.0, 1.0], [1.0, 0.0, 0.0]]), np.array([[1.0, 0.0, 0.0], [0.0, 0.0, 0.0]]),
                     np.array([False, True]), np.zeros(3))
    np.testing.assert_array_equal(T, [[0, 1], [-1, 0], [0, 0], [0, 0], [0, 0], [1, 0]])
    units, bad = _unit_axes(np.array([[0.0, 3.0, 4.0], [0.0, 0.0, 0.0]]))
    assert bad == 1
    units, bad = _unit_axes(np.array([[0.0, 3.0, 4.0]]))
    assert bad is None and np.array_equal(units, [[0.0, 0.6, 0.8]])


def test_the_kernels_take_any_layout_and_nothing():
    """Views, transposes, lists and empty grasps: the kernels get contiguous float64 copies, and no contact or no
    joint is an empty answer."""
    rng = np.random.default_rng(5)
    normals = rng.normal(size=(3, 6))[:, ::2]  # a strided view
    directions = np.asfortranarray(rng.normal(size=(3, 3)))
    has = [True, False, True]
    expected = numpy_frames(np.array(normals), np.array(directions), np.array(has))
    assert _bitwise_equal(contact_frames(normals, directions, has), expected)
    assert contact_frames(np.zeros((0, 3)), np.zeros((0, 3)), np.zeros(0, dtype=bool)).shape == (0, 3, 3)
    assert joint_twists(np.zeros((0, 3)), np.zeros((0, 3)), np.zeros(0, dtype=bool), np.zeros(3)).shape == (6, 0)
    assert _unit_axes(np.zeros((0, 3)))[1] is None


@pytest.mark.parametrize("field", ["normal", "direction"])
def test_a_bad_vector_is_named_by_the_contacts_field(field):
    normals, directions = np.eye(3), np.eye(3)[[1, 2, 0]]
    if field == "normal":
        normals[2] = np.nan
    else:
        directions[1] = normals[1] * -3.0  # parallel to its normal
    with pytest.raises(InvalidGraspError) as error:
        contact_frames(normals, directions, np.ones(3, dtype=bool), field="hand.contacts")
    assert error.value.field == f"hand.contacts[{2 if field == 'normal' else 1}].{field}"
