"""Roll zero dynamics (paper section 3.2, eq. 24-27, Fig. 3)."""
import numpy as np
import pytest

from auv_cosim.models.roll import (PAPER_BUOYANCY_EXCESS_MASS, eigenvalue_locus, is_stable,
                                   roll_matrix, verdict)


@pytest.fixture(scope="module")
def paper(flatfish):
    return flatfish.with_buoyancy_excess(PAPER_BUOYANCY_EXCESS_MASS)


def test_paper_values_give_eq27(paper):
    assert paper.B == pytest.approx(14391.27, abs=0.01)
    for U in (0.0, 0.7, 1.5):
        A = roll_matrix(paper, U)
        assert A[0, 0] == pytest.approx(-1.8566 * U, abs=5e-5 * max(U, 1))
        assert A[0, 1] == pytest.approx(-0.1955, abs=5e-5)
        assert (A[1, 0], A[1, 1]) == (1.0, 0.0)


def test_marginal_at_rest_and_real_negative_at_cruise(paper):
    locus = eigenvalue_locus(paper, np.array([0.0, 1.5]))
    at_rest, cruise = locus
    np.testing.assert_allclose(sorted(v.imag for v in at_rest.values), [-0.442, 0.442], atol=5e-4)
    assert all(abs(v.real) < 1e-12 for v in at_rest.values)
    assert at_rest.verdict == "marginally stable"
    assert all(v.imag == 0 and v.real < 0 for v in cruise.values)
    assert cruise.verdict == "asymptotically stable"
    assert is_stable(locus)


def test_default_neutral_buoyancy_is_stable_too(flatfish):
    locus = eigenvalue_locus(flatfish, np.linspace(0, 1.5, 16))
    assert is_stable(locus)
    assert all(item.verdict == "asymptotically stable" for item in locus[1:])


def test_centre_of_buoyancy_below_gravity_is_unstable(flatfish):
    flipped = flatfish.replace(r_B=(-0.022, 0.0, 0.015))
    locus = eigenvalue_locus(flipped, np.array([0.0, 1.0]))
    assert locus[0].verdict == "unstable" and not is_stable(locus)


def test_verdict_classes():
    assert verdict(np.array([-1.0, -2.0])) == "asymptotically stable"
    assert verdict(np.array([1j, -1j])) == "marginally stable"
    assert verdict(np.array([0.1, -1.0])) == "unstable"
