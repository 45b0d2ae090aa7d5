"""The flexible-joint manipulator of slide 8 (spec A.12) as a worked output-feedback example."""

import numpy as np
import pytest

from adaptctl.models.flexible_joint import theta_of
from adaptctl.scenarios import get


@pytest.fixture(scope="module")
def run():
    return get("khalil-flexjoint").run()


def test_parameters_of_slide_8():
    th = theta_of(I=1.0, J=0.5, M=0.2, L=1.0, k=1.0, g=9.81)
    assert th == pytest.approx({"theta1": 1.962, "theta2": 3.0, "theta3": 3.924, "theta4": 2.0})
    # the over-parametrisation behind the slide's remark: theta_3 = theta_1 theta_4 I
    # (spec A.12 writes theta_1 theta_4 J, which holds only for I = J; here I = 2 J)
    assert th["theta3"] == pytest.approx(th["theta1"] * th["theta4"] * 1.0)
    assert th["theta3"] != pytest.approx(th["theta1"] * th["theta4"] * 0.5)


def test_output_feedback_tracks_and_all_four_estimates_converge(run):
    res, setup, _ = run
    assert res.ok
    late = res.t >= res.t[-1] - 10
    assert np.max(np.abs(res.tracking_error[late])) < 1e-5
    for k, est in res.estimates.items():
        assert est[0] == pytest.approx(0.7 * setup.theta_true[k])
        assert est[-1] == pytest.approx(setup.theta_true[k], rel=1e-3), k
    # the computed saturation levels are active only during the observer's peaking
    sat = res.signal("psi") != res.signal("psi_s")
    assert not np.any(sat[res.t > 1.0])


def test_single_sinusoid_reference_is_reported_not_exciting():
    rep = get("khalil-flexjoint").design_report({"r_amp2": "0", "r_amp3": "0", "T": "60"})
    assert "NOT exciting" in rep.entry("PE level").note
