"""The uncertainty bounds (15)-(16) of the sliding paper (adaptctl.analysis.sliding_bounds),
against independent facts: the robot's Delta transcribed by hand from docs/sliding.md (41)-(42),
alpha of its u-terms and epsilon_L of its nominal model in closed form, Delta = 0 with the
hat model equal to the true one, and the Lyapunov bound of a scalar (22)."""

import numpy as np
import pytest

from adaptctl.analysis import sliding_bounds as sb
from adaptctl.models.flexjoint_sliding import NOMINAL, TRUE, flexjoint_affine

# a region that contains the origin (so cos of the sin's argument reaches 1 in the hull)
REGION = sb.Region(z_lo=np.array([-0.2, -3.0, -3000.0, -40000.0]),
                   z_hi=np.array([2.2, 10.0, 3000.0, 40000.0]),
                   e_lo=np.array([-0.3, -600.0, -8000.0]), e_hi=np.array([0.4, 600.0, 9000.0]),
                   u_lo=-50.0, u_hi=80.0)
FAST = dict(n_samples=3000, n_starts=2, epsilons=[0.0, 1000.0])


def _psi4(z, u, p):
    """psi_o4 of (42) in z (docs/sliding.md), by hand."""
    Jm, Ma, Ka, Km, Bm = (p[k] for k in ("Jm", "Ma", "Ka", "Km", "Bm"))
    z1, z2, z3, z4 = z
    return (-Bm * z4 - (Ka + Km) * z3 - Bm * Ka * z2
            - Ma * Km * np.sin(z1 + (z3 + Bm * z2) / Km) + (Bm**2 - Km) / Jm * u)


def _delta_by_hand(z, e, u, p, ph):
    zh = (z[0], z[1] - e[0], z[2] - e[1], z[3] - e[2])
    return np.array([0.0, (1 / p["Jm"] - 1 / ph["Jm"]) * u,
                     (-p["Bm"] / p["Jm"] + ph["Bm"] / ph["Jm"]) * u,
                     _psi4(z, u, p) - _psi4(zh, u, ph)])


def test_delta_equals_the_hand_transcription():
    rng = np.random.default_rng(3)
    m = flexjoint_affine()
    lo = np.r_[REGION.z_lo, REGION.e_lo, REGION.u_lo]
    hi = np.r_[REGION.z_hi, REGION.e_hi, REGION.u_hi]
    W = lo + (hi - lo) * rng.random((50, 8))
    got = sb.delta(m, TRUE, NOMINAL, W[:, :4], W[:, 4:7], W[:, 7])
    want = np.array([_delta_by_hand(w[:4], w[4:7], w[7], TRUE, NOMINAL) for w in W])
    np.testing.assert_allclose(got, want, rtol=1e-10, atol=1e-6)


def test_alpha_and_epsilon_L_in_closed_form():
    B = sb.uncertainty_bounds(flexjoint_affine(), TRUE, NOMINAL, REGION, **FAST)
    t, h = TRUE, NOMINAL
    c2 = 1 / t["Jm"] - 1 / h["Jm"]
    c3 = -t["Bm"] / t["Jm"] + h["Bm"] / h["Jm"]
    # (15): [Delta_2, Delta_3] = [c2, c3] u, largest at the larger |u| end
    assert B.alpha.value == pytest.approx(80.0 * np.hypot(c2, c3), rel=1e-9)
    # d psi_hat_4 / d(z2, z3, z4) = (-Bm Ka - Ma Bm cos, -(Ka + Km) - Ma cos, -Bm): cos = 1
    eps = np.sqrt((h["Bm"] * h["Ka"] + h["Ma"] * h["Bm"]) ** 2
                  + (h["Ka"] + h["Km"] + h["Ma"]) ** 2 + h["Bm"] ** 2)
    assert B.epsilon_L.value == pytest.approx(eps, rel=1e-9)
    # (16) with the Lipschitz pair at random points of the region
    rng = np.random.default_rng(5)
    lo = np.r_[REGION.z_lo, REGION.e_lo, REGION.u_lo]
    hi = np.r_[REGION.z_hi, REGION.e_hi, REGION.u_hi]
    W = lo + (hi - lo) * rng.random((2000, 8))
    d4 = np.abs(sb.delta(flexjoint_affine(), TRUE, NOMINAL, W[:, :4], W[:, 4:7], W[:, 7])[:, 3])
    bound = B.epsilon_L.value * np.linalg.norm(W[:, 4:7], axis=1) + B.varphi_L.value
    assert np.all(d4 <= bound * (1 + 1e-9))
    # varphi(epsilon) decreases with epsilon, and varphi(0) = max |Delta_n| >= every sample
    (e0, r0), (e1, r1) = B.varphi
    assert e0 == 0.0 and r0.value >= d4.max() and r1.value < r0.value


def test_hat_equal_to_true_gives_zero_alpha_and_varphi_L():
    B = sb.uncertainty_bounds(flexjoint_affine(), TRUE, TRUE, REGION, **FAST)
    assert B.alpha.value == 0.0
    assert B.varphi_L.value <= 1e-9 * B.max_abs_delta_n.value


def test_perturbation_check_scalar_case():
    # n = 2: D = -theta_2/theta_1 = -5, P = 1/10, epsilon* = 5,
    # bound = 2 P (alpha + varphi) / (1 - 2 P eps) = (alpha + varphi) / (5 - eps)
    pc = sb.perturbation_check([1.0, 5.0], 2.0, [(1.0, 3.0), (6.0, 0.0)])
    assert pc["epsilon_star"] == pytest.approx(5.0)
    q0, q1 = pc["pairs"]
    assert q0["bound"] == pytest.approx(5.0 / 4.0) and q0["epsilon_ok"] and not q0["sliding_ok"]
    assert not q1["epsilon_ok"] and q1["bound"] == float("inf")
    assert sb.perturbation_check([2.0, 5.0], 0.1, [(0.0, 0.0)])["pairs"][0]["sliding_ok"]


@pytest.mark.slow
def test_design_report_of_the_nominal_scenario():
    from adaptctl.scenarios import get

    rep = get("sliding-flexjoint-nominal").design_report({"T": 2.0})
    for name in ("(20) identity", "b Hurwitz", "xi Hurwitz", "D Hurwitz, poles at -theta",
                 "k_o > k_c", "(15) along the run", "(16) along the run",
                 "(21) theta_1 > |z~_2|"):
        assert rep[name] == "holds", name
    assert rep["Gamma"].tolist() == [-13.0, -33.0, -31.0, -10.0]
    assert rep["(15)-(16) imply (21)"] == "FAILS"
    assert get("sliding-flexjoint-nominal").design_report(
        {"T": 0.5, "k_c": 2000.0})["k_o > k_c"] == "FAILS"
