"""Wind, drag, kicks: closed forms, the Dryden spectrum, RotorPy's number, kernel vs reference."""

import itertools
import math

import gymnasium as gym
import numpy as np
import pytest
from scipy import signal

from quad_env import TS, KickModel, QuadrotorParams, WindModel, _kernel, dynamics
from quad_env.disturbances.batch import Disturbances
from quad_env.disturbances.wind import TURBULENCE_PRESETS, dryden_psd, dryden_scales
from quad_env.sim.rotations import quat_to_matrix

CF = QuadrotorParams.preset("crazyflie")
DRAGGY = QuadrotorParams().replace(drag_xy=0.12, drag_z=0.2, rotor_drag_xy=1e-4, rotor_drag_z=5e-5)


def test_drag_force_in_a_steady_wind_is_the_closed_form():
    """Level hover at rest in a wind w: m a = (d + Σω k) ⊙ w (horizontal), eq. of the docs."""
    p = DRAGGY
    x = dynamics.hover_state(p)
    wind = np.array([3.0, -2.0, 0.5])
    acc = dynamics.derivative(x, x[13:], p, wind=wind)[3:6]
    spin = 4 * p.hover_omega
    expected = np.array(
        [
            (p.drag_xy + p.rotor_drag_xy * spin) * wind[0],
            (p.drag_xy + p.rotor_drag_xy * spin) * wind[1],
            (p.drag_z + p.rotor_drag_z * spin) * wind[2],
        ]
    )
    np.testing.assert_allclose(acc * p.mass, expected, rtol=1e-12, atol=1e-15)


def test_drag_and_wind_force_match_rotorpy():
    """RotorPy 3.0.0 (rotorpy/vehicles/multirotor.py, Multirotor.compute_body_wrench with
    crazyflie_params, aero=True, zero body rates), recorded by hand: body rotation vector
    (0.3, −0.2, 0.5) rad, v = (1.5, −0.7, 0.4) m/s, wind (−2, 3, 0.5) m/s, rotors (1700, 1850,
    1800, 1750) rad/s. Its rotor drag H = −ω_i diag(k_d, k_d, k_z) v_air summed over rotors
    (c_D, k_h, k_flap are 0 for the Crazyflie) gives this world-frame force, N."""
    rotorpy_world_drag = np.array([-0.02563216524248864, 0.0264708026522323, 0.00202773731124022])
    rotvec = np.array([0.3, -0.2, 0.5])
    angle = np.linalg.norm(rotvec)
    q = np.concatenate([[math.cos(angle / 2)], math.sin(angle / 2) * rotvec / angle])
    x = np.zeros(17)
    x[3:6], x[6:10], x[13:] = [1.5, -0.7, 0.4], q, [1700.0, 1850.0, 1800.0, 1750.0]
    wind = np.array([-2.0, 3.0, 0.5])
    acc = dynamics.derivative(x, x[13:], CF, wind=wind)[3:6]
    thrust = CF.kt * (x[13:] ** 2).sum() * quat_to_matrix(q)[:, 2]
    ours = CF.mass * (acc + np.array([0.0, 0.0, CF.g])) - thrust
    np.testing.assert_allclose(ours, rotorpy_world_drag, rtol=1e-9)


@pytest.mark.parametrize("motor", [True, False])
def test_kernel_with_wind_and_wrench_matches_the_numpy_reference(motor):
    rng = np.random.default_rng(4)
    n, substeps = 70, 3
    states = np.tile(dynamics.hover_state(DRAGGY), (n, 1))
    states[:, 3:6] = rng.normal(0, 2, (n, 3))
    states[:, 10:13] = rng.normal(0, 3, (n, 3))
    q = rng.normal(size=(n, 4))
    states[:, 6:10] = q / np.linalg.norm(q, axis=1, keepdims=True)
    cmds = DRAGGY.omega_max * rng.uniform(0.3, 0.9, (n, 4))
    params = np.tile(DRAGGY.as_array(), (n, 1))
    params[:, 0] *= rng.uniform(0.8, 1.2, n)
    wind = rng.normal(0, 3, (n, substeps, 3))
    ext = rng.normal(0, 0.5, (n, 6)) * [1, 1, 1, 0.01, 0.01, 0.01]
    expected = dynamics.integrate(states, cmds, params, TS, substeps, motor, wind, ext, 0.03)
    got = states.copy()
    _kernel.integrate(
        got, cmds, params, _kernel.step_settings(TS, substeps, motor, 0.03), _kernel.Air(wind, ext)
    )
    np.testing.assert_allclose(got, expected, rtol=1e-11, atol=1e-11)


def test_mil_f_8785c_scales_and_intensities():
    """h = 100 ft, W20 = 30 kt: L_w = 100 ft, L_u = 100/0.2593^1.2 ft = 505.17 ft,
    σ_w = 3 kt·(0.514444), σ_u = σ_w / 0.2593^0.4 (hand-computed, MIL-F-8785C 3.7.2.3)."""
    scales, sigma = dryden_scales(100 * 0.3048, TURBULENCE_PRESETS["moderate"])
    k = 0.177 + 0.000823 * 100
    np.testing.assert_allclose(scales / 0.3048, [100 / k**1.2, 100 / k**1.2, 100], rtol=1e-12)
    np.testing.assert_allclose(scales[0] / 0.3048, 505.17, rtol=1e-4)
    sw = 0.1 * 30 * 0.514444
    np.testing.assert_allclose(sigma, [sw / k**0.4, sw / k**0.4, sw], rtol=1e-12)


def test_turbulence_has_the_dryden_power_spectral_density():
    """Welch PSD of the generated air velocity (40 independent 160 s records at the 400 Hz
    physics rate) against the Dryden PSD, band by band, within 4 standard errors of the
    estimate (plus 1 % for the discretisation), for 2/τ ≤ ω ≤ min(60/τ, 0.25/h); and each
    component's variance within 4 standard errors of σ²."""
    model = WindModel(mean=(8.0, 0.0, 0.0), sigma=(1.5, 1.0, 0.6), altitude=3.0, airspeed=20.0)
    n, substeps, seconds = 40, 4, 160.0
    steps = round(seconds / TS)
    dist = Disturbances(n, model, None, substeps)
    rngs = [np.random.default_rng(s) for s in range(n)]
    rows = np.arange(n)
    dist.restart(rngs, rows)
    record = np.empty((n, steps * substeps, 3))
    for k in range(steps):
        dist.step(rngs, rows)
        record[:, k * substeps : (k + 1) * substeps] = dist.wind
    gust = record - np.array(model.mean)
    fs = substeps / TS
    nperseg = 16384
    f, pxx = signal.welch(gust, fs=fs, nperseg=nperseg, axis=1)  # one-sided, per Hz
    omega = 2 * np.pi * f
    segments = n * (2 * (gust.shape[1] // nperseg) - 1)
    for axis, name in enumerate("uvw"):
        scale, sigma = model.scales[axis], model.intensities[axis]
        tau = scale / 20.0
        est = pxx[:, :, axis].mean(axis=0) / (2 * np.pi)  # per rad/s
        exact = dryden_psd(omega, sigma, scale, 20.0, name)
        # up to 60/τ, and below ω h = 0.25 (h the RK4 step), where the sampled spectrum is
        # within 1 % of the continuous one (it aliases above)
        edges = np.geomspace(2.0 / tau, min(60.0 / tau, 0.25 * fs), 8)
        for lo, hi in itertools.pairwise(edges):
            band = (omega >= lo) & (omega < hi)
            ratio = est[band].sum() / exact[band].sum()
            # Hann, 50 % overlap: about 1/√(0.95 K) per bin, and one independent bin per
            # 1.5 (its equivalent noise bandwidth)
            stderr = 1.0 / math.sqrt(0.95 * segments * band.sum() / 1.5)
            assert abs(ratio - 1.0) < 4 * stderr + 0.01, (name, lo, ratio, stderr)
        var = gust[:, :, axis].var()
        # variance of the sample variance: 2σ⁴ τ_c / T per record (τ_c ~ correlation time)
        stderr = math.sqrt(2 * 2 * tau / (seconds * n))
        assert var / sigma**2 == pytest.approx(1.0, abs=4 * stderr), name


def test_mean_wind_drawn_per_episode_and_the_env_reports_the_air():
    model = {"speed": (2.0, 5.0)}
    env = gym.make("quad_env/Hover-v1", params="crazyflie", wind=model)
    speeds = []
    for seed in range(20):
        env.reset(seed=seed)
        env.step(np.full(4, CF.hover_action))
        w = env.unwrapped.wind
        assert w[2] == 0.0
        speeds.append(np.hypot(w[0], w[1]))
    assert min(speeds) >= 2.0 and max(speeds) <= 5.0 and np.ptp(speeds) > 1.0


def test_a_kick_changes_momentum_by_force_times_duration():
    """Ideal plant, hover thrust, no drag: v after the episode = Σ F_k Δt / m exactly."""
    p = QuadrotorParams()
    env = gym.make(
        "quad_env/Hover-v1",
        plant="ideal",
        kicks={"rate": 5.0, "force": 0.8, "duration": 0.03},
        max_attitude_error=None,
    ).unwrapped
    env.reset(seed=2, options={"state": dynamics.hover_state(p)})
    impulse = np.zeros(3)
    kicked = 0
    for _ in range(200):
        env.step(np.full(4, p.hover_action))
        f = env.pipeline.disturbances.ext[0, :3]
        if f.any():
            kicked += 1
            np.testing.assert_allclose(np.linalg.norm(f), 0.8, rtol=1e-12)
        impulse += f * TS
    assert kicked >= 9  # about 5/s · 2 s kicks of 3 steps each
    np.testing.assert_allclose(env.state[3:6], impulse / p.mass, rtol=1e-9, atol=1e-12)


def test_kicks_arrive_at_their_rate():
    """Poisson arrivals: the count over 1000 s of 10 envs is 2/s·10⁴ s within 4 σ."""
    n, steps = 10, 100_000
    dist = Disturbances(n, None, KickModel(rate=2.0, force=1.0), 4)
    rngs = [np.random.default_rng(s) for s in range(n)]
    rows = np.arange(n)
    dist.restart(rngs, rows)
    count = 0
    for _ in range(steps):
        dist.step(rngs, rows)
        count += int((dist._left == 1).sum())  # a one-step kick reads 1 on its step only
    expected = n * steps * (1 - math.exp(-2.0 * TS))
    assert abs(count - expected) < 4 * math.sqrt(expected), (count, expected)


@pytest.mark.parametrize(
    ("kwargs", "match"),
    [
        ({"wind": {"mean": (1, 0, 0)}}, "through its drag"),
        ({"params": "crazyflie", "wind": {"turbulence": "gale"}}, "unknown wind.turbulence"),
        ({"params": "crazyflie", "wind": {"mean": (1, 0)}}, "3 numbers"),
        ({"params": "crazyflie", "wind": {"mean": (1, 0, 0), "speed": (1, 2)}}, "not both"),
        ({"params": "crazyflie", "wind": {"turbulence": "light", "sigma": (1, 1, 1)}}, "one of"),
        ({"params": "crazyflie", "wind": {"speed": (3, 1)}}, "low <= high"),
        ({"params": "crazyflie", "wind": {"gust": 1}}, "unknown field"),
        ({"kicks": {"rate": -1}}, "kicks.rate"),
        ({"kicks": {"duration": 0}}, "kicks.duration"),
        ({"kicks": 3}, "KickModel"),
    ],
)
def test_bad_disturbances_raise(kwargs, match):
    with pytest.raises(ValueError, match=match):
        gym.make("quad_env/Hover-v1", **kwargs)


def test_still_air_and_no_kicks_leave_the_plant_untouched():
    """A wind model with nothing in it steps exactly like no wind (same seed)."""
    a = gym.make("quad_env/Flip-v1", params=DRAGGY)
    b = gym.make("quad_env/Flip-v1", params=DRAGGY, wind={}, kicks={"rate": 0.0})
    oa, _ = a.reset(seed=5)
    ob, _ = b.reset(seed=5)
    for _ in range(50):
        act = np.full(4, DRAGGY.hover_action) + 0.05
        oa, *_ = a.step(act)
        ob, *_ = b.step(act)
    np.testing.assert_array_equal(oa, ob)


def test_drag_at_the_centre_of_pressure_pitches_the_vehicle_downwind():
    """Level, at rest, wind w along +x, drag acting a above the centre of mass: the drag
    F = d w pushes +x at (0, 0, a), so Iy Ω̇_y = a d w (r × F), and nothing about x or z."""
    p, a, w = DRAGGY, 0.03, 4.0
    x = dynamics.hover_state(p)
    rate_dot = dynamics.derivative(x, x[13:], p, wind=np.array([w, 0, 0]), torque_arm=a)[10:13]
    d = p.drag_xy + p.rotor_drag_xy * 4 * p.hover_omega
    np.testing.assert_allclose(rate_dot, [0.0, a * d * w / p.Iy, 0.0], atol=1e-12)
