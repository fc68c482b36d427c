"""Release methods: Fig. 4.13 composition (S66 4.4.2.2, digest M17) and free liftoff."""

import numpy as np
import pytest

from mcloads.inputs.distributions import Constant
from mcloads.inputs.release import (ControlledRelease, FreeRelease, InstantaneousRelease,
                                    controlled_holddown_fraction, controlled_release_force,
                                    free_liftoff_time)

DT = 0.001


FIG_4_13 = {"hold_time": 0.0, "motion_delay": 0.1, "aux_arm_duration": 0.102,
            "riseoff_duration": 0.164, "arm_disconnect": 0.6, "arm_weight_duration": 1.0,
            "aux_arm_force": 5000.0, "riseoff_force": 2000.0, "arm_weight": 3000.0,
            "residual_fraction": 0.05}


def _fig_4_13_release(preload_thrust=400_000.0, weight=300_000.0, values=FIG_4_13):
    # seed 000 Fig. 4.13 timings: motion at 0.1 s, aux arm 0.102 s and rise-off 0.164 s of
    # motion, arms disconnect at 0.6 s, arm weight 0-1.0 s. Levels are illustrative.
    t = np.arange(0, 1.5 + DT / 2, DT)
    thrust = np.full(t.size, preload_thrust)
    return t, ControlledRelease({}).realize(t, values, thrust, weight, 0.0)


def _point_composition(t, preload, v=FIG_4_13):
    """The Fig. 4.13 composition at point values (no cell averaging)."""
    h = controlled_holddown_fraction(t, 0.0, v["motion_delay"], v["arm_disconnect"],
                                     v["residual_fraction"])
    return controlled_release_force(t, 0.0, preload, h, v["motion_delay"], v["aux_arm_duration"],
                                    v["riseoff_duration"], v["arm_weight_duration"],
                                    v["aux_arm_force"], v["riseoff_force"], v["arm_weight"])


def _steps(t, f, min_jump):
    jumps = np.flatnonzero(np.abs(np.diff(f)) > min_jump)
    return t[jumps + 1], np.diff(f)[jumps]


def test_fig_4_13_step_locations_within_one_step():
    t = np.arange(0, 1.5 + DT / 2, DT)
    f = _point_composition(t, 104_000.0)
    times, jumps = _steps(t, f, 1000.0)  # bleed slope is ~200 lbf per step
    # "initially all these forces are acting": no step at motion start (the bleed begins
    # there); aux arm off, rise-off off, arms off (residual step), arm weight off
    np.testing.assert_allclose(times, [0.202, 0.264, 0.6, 1.0], atol=DT + 1e-12)
    np.testing.assert_allclose(jumps, [-5000.0, -2000.0, 0.05 * 104_000.0, 3000.0],
                               atol=210.0)  # each jump also holds one ~200 lbf bleed step
    _, h = _fig_4_13_release()
    assert h.events["motion_start"][0] == pytest.approx(0.1)
    assert h.events["aux_arm_off"][0] == pytest.approx(0.202)
    assert h.events["riseoff_off"][0] == pytest.approx(0.264)
    assert h.events["arm_disconnect"][0] == pytest.approx(0.6)


def test_fig_4_13_levels_and_static_balance():
    t, h = _fig_4_13_release()
    f = h.force[0]
    at = lambda s: f[int(round(s / DT))]
    # the static clamp tension at motion start holds a vehicle at steady thrust still:
    # thrust (400 kip) + launcher force = weight (300 kip), arm weight, aux arm and rise-off
    # forces included (P = 400 - 300 - 3 + 5 + 2 = 104 kip)
    assert h.preload[0] == pytest.approx(104_000.0)
    assert 400_000.0 + f[t < 0.1 - DT] == pytest.approx(300_000.0, rel=1e-14)
    assert at(0.15) == pytest.approx(-104_000.0 * (1 - 0.95 * 0.05 / 0.5) + 5000 + 2000 - 3000)
    assert at(0.7) == pytest.approx(-3000.0)
    assert at(1.2) == 0.0
    # the split the campaign uses: other forces as given, the clamp times holddown_shape
    np.testing.assert_allclose(f, h.other_force[0] - h.preload[0] * h.holddown_shape[0],
                               rtol=0, atol=1e-9)
    assert h.clamp_until[0] == pytest.approx(0.1)
    assert np.all(h.holddown_shape[0][t <= 0.1 - DT] == 1.0)
    assert h.other_force[0][int(round(0.05 / DT))] == pytest.approx(5000 + 2000 - 3000)


def test_sampled_mechanism_force_keeps_the_impulse():
    """Cell-averaged samples, linear in between: the integral equals the exact one."""
    v = dict(FIG_4_13, motion_delay=0.10037, aux_arm_duration=0.10211,
             riseoff_duration=0.16433, arm_disconnect=0.60071, arm_weight_duration=1.00029)
    t, h = _fig_4_13_release(values=v)
    fine = np.linspace(0.0, 1.5, 1_500_001)  # exact integral of the point composition
    exact = np.trapezoid(_point_composition(fine, h.preload[0], v), fine)
    assert np.trapezoid(h.force[0], t) == pytest.approx(exact, rel=2e-7)
    # analytic for the parts: aux arm F (t_m + d_aux), rise-off F (t_m + d_ro), arm weight
    other = np.trapezoid(h.other_force[0], t)
    # (cell averages: sum f_k dt covers [-dt/2, end]; the trapezoid's half first cell
    # takes that half cell off again)
    analytic = (5000.0 * (0.10037 + 0.10211) + 2000.0 * (0.10037 + 0.16433)
                - 3000.0 * 1.00029)
    assert other == pytest.approx(analytic, rel=1e-12)


@pytest.mark.parametrize("delay", [0.0003, 0.0007, 0.0042])
def test_unsymmetric_pulse_shorter_than_dt_keeps_its_impulse(delay):
    """The second arm lets go ``delay`` after the first: the arms' difference integrates to
    ``delay`` exactly (int h(t - d) - h(t) dt = d), also for a pulse shorter than a step
    (point samples would give 0 or dt)."""
    t = np.arange(0, 2, DT)
    vals = {k: np.array([x]) for k, x in dict(FIG_4_13, hold_time=0.4).items()}
    for method, values in ((ControlledRelease({}), vals),
                           (InstantaneousRelease({}), {"hold_time": np.array([0.4])})):
        h = method.realize(t, values, np.full(t.size, 4e5), 3e5, np.array([0.1003]), delay)
        diff = h.holddown_delayed[0] - h.holddown[0]
        assert np.trapezoid(diff, t) == pytest.approx(delay, rel=1e-9)


def test_instantaneous_release_returns_time_and_no_force():
    t = np.arange(0, 3, DT)
    h = InstantaneousRelease({}).realize(t, {"hold_time": np.array([1.5])}, np.full(t.size, 4e5),
                                         3e5, np.array([0.5]))
    assert h.events["release"][0] == 2.0
    assert h.events["motion_start"][0] == 2.0 and h.clamp_until[0] == 2.0
    assert not h.force.any() and h.holddown_shape is None
    assert h.preload[0] == pytest.approx(1e5)


def test_free_liftoff_time_slow_ramp_within_1_percent():
    # total thrust rising 100,000 lbf/s from 250,000 lbf; weight 301,000 lbf -> 0.51 s
    t = np.arange(0, 2.0, 0.01)
    thrust = 250_000.0 + 100_000.0 * t
    assert free_liftoff_time(t, thrust, 301_000.0) == pytest.approx(0.51, rel=0.01)
    assert free_liftoff_time(t, thrust, 1e7) == np.inf


def test_free_release_has_no_mechanism_force():
    t = np.arange(0, 1, DT)
    h = FreeRelease({}).realize(t, {}, 4e5 * t, 3e5, np.array([0.5]))
    assert not h.force.any()
    assert h.events["liftoff_estimate"][0] == pytest.approx(0.75, abs=DT)


def test_controlled_release_clamp_until_motion_start():
    # The holddown restrains the vehicle until motion start (the campaign keeps the launcher
    # connection bilateral until clamp_until); the mechanism forces applied as given are
    # the aux arm, rise-off and arm weight.
    t = np.arange(0, 2, DT)
    values = {k: np.array([x]) for k, x in dict(FIG_4_13, hold_time=0.4).items()}
    h = ControlledRelease({}).realize(t, values, np.full(t.size, 4e5), 3e5, np.array([0.1]))
    assert h.events["release"][0] == pytest.approx(0.5)
    assert h.clamp_until[0] == pytest.approx(0.6) == h.events["motion_start"][0]
    assert h.applied_force is h.other_force
    assert h.other_force[0][t < 0.6] == pytest.approx(5000.0 + 2000.0 - 3000.0)
    assert 4e5 + h.force[0][t < 0.6] == pytest.approx(3e5)  # static at steady thrust
