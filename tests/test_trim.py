"""Trim over the paper's envelope and every class of impossible trim."""
import copy
import math

import numpy as np
import pytest

from design.flight.locus import default_speeds
from design.flight.trim import RESIDUAL_TOLERANCE, TrimError, trim
from models.aero import build_aero_model
from models.rigid_body import RigidBodyModel


@pytest.fixture(scope="module")
def locus(faser):
    return [trim(faser, V, 0.0, thrust_limit="none") for V in default_speeds(30)]


def test_residual_below_tolerance_across_locus(locus):
    assert max(p.residual_norm for p in locus) <= RESIDUAL_TOLERANCE


def test_full_derivative_vanishes_at_trim(faser, locus):
    for p in locus:
        f = faser.derivatives(p.x, p.u)
        assert np.all(np.abs(f[:9]) < 1e-9)
        assert f[9] == pytest.approx(0.0, abs=1e-9)     # level flight: no climb


def test_alpha_falls_with_speed_inside_paper_band(locus):
    alphas = np.degrees([p.alpha for p in locus])
    assert np.all(np.diff(alphas) < 0)
    assert 8.0 < alphas[0] < 11.0      # 50 ft/s; the tables' README gives about 9.3 deg
    assert 0.5 < alphas[-1] < 2.0      # 200 ft/s; about 1.2 deg


def test_elevator_inside_limits_and_thrust_positive(faser, locus):
    limit = faser.data.surface_limit
    assert all(abs(p.elevator) < limit and p.thrust > 0 for p in locus)


def test_propeller_limits_the_level_speed(locus):
    """Full-throttle thrust of the UMN propeller/motor covers the low-speed part of the paper's envelope only."""
    avail = [p.thrust_available for p in locus]
    speeds = [p.speed for p in locus]
    assert avail[0] and not avail[-1]
    first_short = speeds[avail.index(False)]
    assert 30.0 < first_short < 40.0


def test_climb_and_descent(faser):
    level = trim(faser, 25.0, 100.0)
    climb = trim(faser, 25.0, 100.0, gamma=0.05)
    assert climb.thrust > level.thrust
    assert climb.theta == pytest.approx(climb.alpha + 0.05)
    assert climb.residual_norm <= RESIDUAL_TOLERANCE


def test_beyond_clmax(faser):
    with pytest.raises(TrimError, match=r"^lift: .*exceeds CLmax"):
        trim(faser, 3.0, 0.0)


def test_beyond_full_throttle(faser):
    with pytest.raises(TrimError, match=r"^thrust: .*full throttle gives"):
        trim(faser, 40.0, 0.0)


def test_needs_negative_thrust(faser):
    with pytest.raises(TrimError, match=r"^thrust: .*negative thrust"):
        trim(faser, 20.0, 0.0, gamma=-0.3)


def test_elevator_limit(faser_data):
    weak = copy.deepcopy(faser_data)
    weak.tables["dC3_ele"]["data"] = (np.array(weak.tables["dC3_ele"]["data"]) * 0.1).tolist()
    model = RigidBodyModel(weak, build_aero_model(weak))
    with pytest.raises(TrimError, match=r"^elevator: .*position limit"):
        trim(model, 15.24, 0.0, thrust_limit="none")


@pytest.mark.parametrize("kw, field", [({"speed": -5.0}, "speed"), ({"altitude": 30000.0}, "altitude"),
                                       ({"speed": float("nan")}, "speed"), ({"gamma": 2.0}, "gamma")])
def test_bad_arguments_name_the_field(faser, kw, field):
    args = {"speed": 25.0, "altitude": 0.0, "gamma": 0.0}
    args.update(kw)
    with pytest.raises(TrimError, match=f"^{field}"):
        trim(faser, args["speed"], args["altitude"], args["gamma"])
