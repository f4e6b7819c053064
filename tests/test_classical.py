"""Classical baselines: the shared mixer inverse, closed loops on both plants, the linear law."""

import gymnasium as gym
import numpy as np
import pytest
from hypothesis import given
from hypothesis import strategies as st
from hypothesis.extra.numpy import arrays

import controllers
from controllers.classical import AltitudeLoop, Measured
from controllers.geometric import GeometricController, GeometricGains
from controllers.mixer import Mixer
from controllers.rollout import rollout
from quad_env import OBS, QuadrotorParams, dynamics, rotations

P = QuadrotorParams()
MIXER = Mixer(P)


@given(arrays(np.float64, (8, 4), elements=st.floats(0.0, 1.0)))
def test_mixer_inverse_reproduces_feasible_requests_exactly(ratios):
    omega = P.omega_max * ratios
    wrench = MIXER.wrench(omega)
    s, saturated = MIXER.squared_speeds(wrench)
    np.testing.assert_allclose(np.sqrt(s), omega, atol=1e-6 * P.omega_max)
    np.testing.assert_allclose(MIXER.wrench(np.sqrt(s)), wrench, rtol=1e-9, atol=1e-12)
    assert not saturated.any()


@given(arrays(np.float64, (16, 4), elements=st.floats(-1.0, 1.0)), st.floats(0.0, 3.0))
def test_mixer_keeps_the_torque_direction_on_infeasible_requests(unit, stretch):
    limits = np.array([P.max_thrust, 0.845, 0.845, 0.49])
    wrench = unit * limits * (1 + stretch)  # often beyond what the rotors can do
    wrench[:, 0] = np.abs(wrench[:, 0])
    s, _ = MIXER.squared_speeds(wrench)
    assert np.all(s >= 0) and np.all(s <= P.omega_max**2 * (1 + 1e-12))
    big = np.linalg.norm(wrench[:, 1:], axis=1) > 1e-6
    got = MIXER.wrench(np.sqrt(s))[big, 1:]
    want = wrench[big, 1:]
    cos = np.sum(got * want, axis=1) / (np.linalg.norm(got, axis=1) * np.linalg.norm(want, axis=1))
    angle = np.degrees(np.arccos(np.clip(cos, -1, 1)))
    assert np.all(angle < 1.0)


def test_mixer_reduces_thrust_before_torque():
    torque = np.array([0.3, 0.0, 0.0])
    s, saturated = MIXER.squared_speeds(np.r_[P.max_thrust, torque][None])
    got = MIXER.wrench(np.sqrt(s))[0]
    np.testing.assert_allclose(got[1:], torque, atol=1e-9)  # torque delivered in full
    assert got[0] < P.max_thrust and saturated[0]


def settle_time(env, ctrl, tol_deg=1.0):
    x0 = dynamics.hover_state(P)
    tilt = np.radians(30.0) / np.sqrt(2)
    x0[6:10] = rotations.quat_exp(np.array([tilt, tilt, 0.0]))  # 30° about a diagonal axis
    (tr,) = rollout(env, ctrl, [0], [x0])
    assert len(tr.t) == 300 and not tr.failed
    errors = np.degrees(rotations.geodesic_angle(tr.state[:, 6:10], tr.q_ref))
    outside = np.flatnonzero(errors >= tol_deg)
    return (outside[-1] + 1) * 0.01 if outside.size else 0.0


@pytest.mark.parametrize("plant", ["ideal", "full"])
@pytest.mark.parametrize("name", ["geometric", "pid"])
def test_hover_from_30_degrees_settles_within_1_degree_in_under_1s(name, plant):
    env = gym.make("quad_env/Hover-v1", plant=plant)
    t = settle_time(env, controllers.make(name, env))
    print(f"{name} {plant}: settled within 1 deg after {t:.2f} s")
    assert t < 1.0


@pytest.mark.parametrize("plant", ["ideal", "full"])
@pytest.mark.parametrize("name", ["geometric", "pid"])
def test_attitude_tracking_rms_after_2s(name, plant):
    env = gym.make("quad_env/AttitudeTracking-v1", plant=plant)
    ctrl = controllers.make(name, env)
    (tr,) = rollout(env, ctrl, [0])
    assert len(tr.t) == 1000 and not tr.failed
    errs = rotations.geodesic_angle(tr.state[200:, 6:10], tr.q_ref[200:])
    rms = np.degrees(np.sqrt(np.mean(np.square(errs))))
    print(f"{name} {plant}: RMS attitude error after 2 s = {rms:.4f} deg")
    # measured 0.0002° / 0.0011° (geometric, ideal / full), 0.0058° / 0.0025° (PID, whose
    # rate integral is kept small for slow motors, see PIDGains.integral)
    bound = {("geometric", "ideal"): 0.001, ("geometric", "full"): 0.005}
    assert rms <= bound.get((name, plant), {"ideal": 0.02, "full": 0.01}[plant])


@pytest.mark.parametrize("plant", ["ideal", "full"])
@pytest.mark.parametrize("name", ["geometric", "pid"])
def test_flip_outcome_is_recorded(name, plant, record_property):
    """Whether each baseline completes the 1 s roll flip is measured, not asserted."""
    env = gym.make("quad_env/Flip-v1", plant=plant)
    ctrl = controllers.make(name, env)
    (tr,) = rollout(env, ctrl, [0])
    assert np.all(np.isfinite(tr.action)) and np.all(np.abs(tr.action) <= 1)
    lowest_z_axis = rotations.body_z_axis(tr.state[:, 6:10])[:, 2].min()
    final = np.degrees(rotations.geodesic_angle(tr.state[-1, 6:10], np.array([1.0, 0, 0, 0])))
    completed = (not tr.failed) and lowest_z_axis < -0.99 and final < 5.0
    record_property("flip_completed", completed)
    print(
        f"{name} {plant}: flip completed={completed}, final error {final:.2f} deg, "
        f"final z {tr.state[-1, 2]:.2f} m"
    )
    assert tr.failed == (len(tr.t) < 300)  # a failure always ends the episode, early


def test_geometric_torque_matches_the_linearised_law_for_small_errors():
    gains = GeometricGains(natural_frequency=12.0, damping=0.7)
    ctrl = GeometricController(P, gains)
    j = P.inertia
    rng = np.random.default_rng(0)
    for scale in (1e-3, 1e-4):
        err_vec = rng.normal(size=3) * scale
        rate = rng.normal(size=3) * scale
        obs = OBS.pack(
            q=rotations.quat_exp(err_vec)[None],
            omega=rate[None],
            q_ref=np.array([[1.0, 0, 0, 0]]),
            pos=np.array([[0, 0, 2.5]]),
            z_ref=np.array([[2.5]]),
        )
        m = Measured.read(obs.astype(np.float64))
        torque = ctrl.torque(m)[0]
        linear = -j * (gains.k_r * err_vec + gains.k_omega * rate)
        # e_R = θ + O(θ³) and Ω × JΩ = O(Ω²): the residual is second order
        assert np.linalg.norm(torque - linear) < 5 * scale**2 * np.linalg.norm(j) * gains.k_r


@pytest.mark.parametrize("name", ["geometric", "pid"])
def test_altitude_integral_removes_the_offset_of_a_heavier_true_vehicle(name):
    # nominal vehicle for the controller, 20 % heavier true one in the plant
    env = gym.make("quad_env/Hover-v1", max_episode_steps=1000, max_tilt=0.0, max_rate=0.0,
                   randomize={"mass": (1.2, 1.2)})  # fmt: skip
    ends = {}
    for label, altitude in (("PD", AltitudeLoop(integral=0.0)), ("PID", AltitudeLoop())):
        ctrl = controllers.make(name, env, altitude=altitude)
        (tr,) = rollout(env, ctrl, [0])
        assert len(tr.t) == 1000
        ends[label] = 2.5 - tr.state[-1, 2]
    # a PD loop settles where m_nom ω_z² e = Δm g: e = 0.2 · 9.81 / 3² = 0.22 m (closed form)
    w_z = AltitudeLoop().natural_frequency
    assert ends["PD"] == pytest.approx(0.2 * 9.81 / w_z**2, rel=0.05)
    assert abs(ends["PID"]) < 0.02  # 10 s after the start the integral has removed it


@pytest.mark.parametrize(
    ("rotvec", "rates"),
    [
        ((np.pi, 0.0, 0.0), (0.0, 0.0, 0.0)),  # exactly inverted, at rest: Lee 2010's e_R = 0
        ((0.0, np.pi, 0.0), (0.0, 0.0, 0.0)),
        ((np.radians(179.0), 0.0, 0.0), (0.0, 0.0, 0.0)),
        ((np.pi, 0.0, 0.0), (6.0, -6.0, 5.0)),  # inverted and spinning at 10 rad/s
    ],
)
def test_geometric_recovers_from_inverted_where_lee_2010_cannot(rotvec, rates):
    env = gym.make("quad_env/Hover-v1", max_episode_steps=300, altitude=10.0)
    x0 = dynamics.hover_state(P, 10.0)
    x0[6:10] = rotations.quat_exp(np.array(rotvec))
    x0[10:13] = rates

    def fly(ctrl):
        (tr,) = rollout(env, ctrl, [0], [x0])
        ended = len(tr.t) < 300
        return ended, np.degrees(rotations.geodesic_angle(tr.state[-1, 6:10], tr.q_ref[-1]))

    term, err = fly(controllers.make("geometric", env))
    assert not term and err < 1.0  # recovered (measured 0.00° after 3 s)
    lee = GeometricController(P, error_function="lee2010")
    if np.allclose(rates, 0.0) and np.isclose(np.linalg.norm(rotvec), np.pi):
        term, err = fly(lee)
        assert term and err > 170.0  # no torque at all: it falls 10 m still inverted


@pytest.mark.parametrize("name", ["geometric", "pid"])
@pytest.mark.parametrize("rotvec", [(np.pi, 0.0, 0.0), (0.0, np.pi, 0.0)])
def test_recovery_from_inverted_brakes_in_time(name, rotvec):
    # Without the braking curve the saturated linear law overshot by ~100° and the vehicle
    # dropped 2.8–4.6 m; with it (BRAKING_SHARE 0.2): geometric 0.86 / 0.97 m, PID 0.85 /
    # 0.97 m (roll / pitch); at 0.5 it was 2.05 / 1.50 m.
    env = gym.make("quad_env/Hover-v1", max_episode_steps=300, altitude=10.0)
    x0 = dynamics.hover_state(P, 10.0)
    x0[6:10] = rotations.quat_exp(np.array(rotvec))
    ctrl = controllers.make(name, env)
    (tr,) = rollout(env, ctrl, [0], [x0])
    lowest = tr.state[:, 2].min()
    errors = rotations.geodesic_angle(tr.state[:, 6:10], tr.q_ref)
    assert len(tr.t) == 300 and np.degrees(errors[-1]) < 0.5
    assert 10.0 - lowest < 1.3
    # it never swings back past 90° once it came within 30° of level
    first = np.argmax(np.degrees(errors) < 30.0)
    assert np.degrees(max(errors[first:])) < 90.0
