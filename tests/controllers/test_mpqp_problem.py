import numpy as np
import pytest

from controllers.errors import ControlError, InfeasibleProblemError, InvalidInputError, ShapeError
from controllers.mpqp import MPQP, solve

H = np.eye(2)
F = np.zeros((1, 2))
G = np.vstack([np.eye(2), -np.eye(2)])
W = np.ones(4)
E = np.zeros((4, 1))


def test_valid_problem_builds():
    prob = MPQP(H, F, G, W, E, [-1], [1])
    assert (prob.n, prob.p, prob.q) == (2, 1, 4)


@pytest.mark.parametrize("kwargs,match", [
    ({"H": np.ones((2, 3))}, "H must be square"),
    ({"H": np.array([[1.0, 2.0], [0.0, 1.0]])}, "symmetric"),
    ({"H": np.array([[1.0, 0.0], [0.0, -1.0]])}, "positive semi-definite"),
    ({"F": np.zeros((1, 3))}, "F must have shape"),
    ({"G": np.zeros((4, 3))}, "G must have shape"),
    ({"W": np.ones(3)}, "W must have shape"),
    ({"E": np.zeros((4, 2))}, "E must have shape"),
    ({"W": np.array([1.0, np.nan, 1.0, 1.0])}, "W contains NaN"),
    ({"theta_lb": [2.0]}, "theta_lb > theta_ub"),
    ({"G": "abc"}, "numeric"),
])
def test_bad_inputs_name_the_matrix(kwargs, match):
    args = {"H": H, "F": F, "G": G, "W": W, "E": E, "theta_lb": [-1.0], "theta_ub": [1.0]}
    args.update(kwargs)
    with pytest.raises((InvalidInputError, ShapeError), match=match):
        MPQP(**args)


def test_errors_are_value_errors_and_project_errors():
    with pytest.raises(ValueError):
        MPQP(-H, F, G, W, E, [-1], [1])
    with pytest.raises(ControlError):
        MPQP(-H, F, G, W, E, [-1], [1])


def test_empty_feasible_set_is_a_clear_error():
    # U <= -1 and -U <= -1 (U >= 1): no U for any theta
    prob = MPQP(np.eye(1), np.zeros((1, 1)), np.array([[1.0], [-1.0]]), np.array([-1.0, -1.0]),
                np.zeros((2, 1)), [-1], [1])
    with pytest.raises(InfeasibleProblemError, match="infeasible for every theta"):
        solve(prob)


def test_feasible_set_without_interior_is_a_clear_error():
    # theta <= U <= theta: feasible only on the line U = theta, no interior in (U, theta) space
    prob = MPQP(np.eye(1), np.zeros((1, 1)), np.array([[1.0], [-1.0]]), np.array([0.0, 0.0]),
                np.array([[1.0], [-1.0]]), [-1], [1])
    with pytest.raises(InfeasibleProblemError, match="no interior"):
        solve(prob)
