"""The plant against an independent high-precision integration of eq. (1) and closed forms."""

import gymnasium as gym
import numpy as np
import pytest
from scipy.integrate import solve_ivp

import quad_env
from quad_env import QuadrotorParams, _kernel, dynamics

P = QuadrotorParams()


def independent_rhs(t, x, omega):
    """Eq. (1) corrected, written again from scratch: p, v, q (w first), Ω; ideal rotors."""
    kt, kc, arm, m, g = P.kt, P.kc, P.L, P.mass, P.g
    inertia = np.array([P.Ix, P.Iy, P.Iz])
    w2 = omega**2
    # forces and torques from rotor positions and spin directions (RotorPy-style construction)
    positions = np.array([[arm, arm, 0], [-arm, arm, 0], [-arm, -arm, 0], [arm, -arm, 0]])
    spin = np.array([-1.0, 1.0, -1.0, 1.0])
    forces = kt * w2
    torque = sum(np.cross(positions[i], [0, 0, forces[i]]) for i in range(4))
    torque = torque + np.array([0, 0, kc * np.dot(spin, w2)])
    q = x[6:10] / np.linalg.norm(x[6:10])
    qw, qv = q[0], q[1:]
    # R e3 via the quaternion sandwich q ⊗ (0, e3) ⊗ q*
    e3 = np.array([0, 0, 1.0])
    r_e3 = e3 + 2 * qw * np.cross(qv, e3) + 2 * np.cross(qv, np.cross(qv, e3))
    acc = forces.sum() * r_e3 / m - g * e3
    rate = x[10:13]
    q_dot = 0.5 * np.concatenate([[-qv @ rate], qw * rate + np.cross(qv, rate)])
    rate_dot = (np.cross(inertia * rate, rate) + torque) / inertia
    return np.concatenate([x[3:6], acc, q_dot, rate_dot])


def rotor_sequence(n_steps, seed=3):
    rng = np.random.default_rng(seed)
    base = P.hover_action + 0.05 * rng.standard_normal(4)
    t = np.arange(n_steps) * 0.01
    wobble = 0.08 * np.sin(np.outer(t, [3.0, 5.0, 7.0, 2.0]) + rng.uniform(0, 6, 4))
    return np.clip(base + wobble, -1, 1)


def test_ideal_plant_matches_solve_ivp_over_2s():
    env = gym.make("quad_env/Hover-v1", plant="ideal", max_episode_steps=1000)
    x0 = dynamics.hover_state(P, 50.0)  # high enough not to reach the ground in 2 s
    x0[10:13] = [0.4, -0.3, 0.2]
    env.reset(seed=0, options={"state": x0})
    actions = rotor_sequence(200)
    x = x0[:13].copy()
    for a in actions:
        omega = P.omega_max * (a + 1) / 2
        sol = solve_ivp(
            independent_rhs, (0, 0.01), x, args=(omega,), method="DOP853", rtol=1e-10, atol=1e-12
        )
        x = sol.y[:, -1]
        x[6:10] /= np.linalg.norm(x[6:10])
        env.step(a.astype(np.float32).astype(np.float64))
    s = env.unwrapped.state
    ang = np.abs(s[10:13]).max()
    assert ang > 0.05  # the vehicle really rotated
    assert np.abs(s[0:3] - x[0:3]).max() < 1e-6
    assert np.abs(s[3:6] - x[3:6]).max() < 1e-6
    assert np.abs(s[6:10] - x[6:10]).max() < 1e-6


def test_hover_speed_holds_hover_exactly():
    for plant in quad_env.PLANTS:
        env = gym.make("quad_env/Flip-v1", plant=plant, flip_start=10.0, max_episode_steps=-1)
        env.reset(seed=0)
        x0 = env.unwrapped.state
        a = np.full(4, P.hover_action)
        for _ in range(100):
            env.step(a)
        np.testing.assert_allclose(env.unwrapped.state, x0, atol=1e-10, rtol=0)


def test_zero_torque_tumbling_conserves_angular_momentum_and_energy():
    env = gym.make("quad_env/Hover-v1", plant="ideal")
    x0 = dynamics.hover_state(P, altitude=50.0)
    x0[10:13] = [3.0, -1.5, 2.0]  # about no principal axis
    env.reset(seed=0, options={"state": x0})
    inertia = P.inertia

    def momentum_energy(s):
        r = quad_env.sim.rotations.quat_to_matrix(s[6:10])
        return r @ (inertia * s[10:13]), 0.5 * s[10:13] @ (inertia * s[10:13])

    h0, e0 = momentum_energy(x0)
    equal = np.full(4, 2 * 150.0 / P.omega_max - 1)  # equal rotors: Γ = 0 exactly, eq. (2)
    for _ in range(100):
        env.step(equal)
    s = env.unwrapped.state
    h1, e1 = momentum_energy(s)
    assert np.linalg.norm(h1 - h0) / np.linalg.norm(h0) < 1e-8
    assert abs(e1 - e0) / e0 < 1e-8
    assert np.linalg.norm(s[10:13] - x0[10:13]) > 0.1  # Ω itself changed: it did tumble


def test_pure_roll_command_gives_gamma_x_over_ix():
    hi, lo = 300.0, 150.0
    omega = np.array([hi, hi, lo, lo])
    gamma_x = P.kt * P.L * 2 * (hi**2 - lo**2)
    x0 = dynamics.hover_state(P)
    deriv = dynamics.derivative(x0, omega, P, motor=False)
    assert deriv[10] == pytest.approx(gamma_x / P.Ix, rel=1e-12)
    assert abs(deriv[11]) < 1e-12 and abs(deriv[12]) < 1e-12
    # through the env: Ω_x(Ts) = Γx/Ix · Ts exactly, as (JΩ) × Ω = 0 for a pure roll
    env = gym.make("quad_env/Hover-v1", plant="ideal")
    env.reset(seed=0, options={"state": x0})
    env.step(2 * omega / P.omega_max - 1)
    assert env.unwrapped.state[10] == pytest.approx(gamma_x / P.Ix * 0.01, rel=1e-12)


def test_motor_reaches_63_percent_at_one_time_constant():
    env = gym.make("quad_env/Hover-v1", plant="full", max_tilt=0.0, max_rate=0.0)
    x0 = dynamics.hover_state(P)
    w0 = x0[13]
    env.reset(seed=0, options={"state": x0})
    steps = round(P.motor_tau / 0.01)
    for _ in range(steps):
        env.step(np.ones(4))
    fraction = (env.unwrapped.state[13:] - w0) / (P.omega_max - w0)
    np.testing.assert_allclose(fraction, 1 - np.exp(-1), atol=1e-6)


@pytest.mark.parametrize("motor", [True, False])
def test_numba_kernel_matches_numpy_twin(motor):
    rng = np.random.default_rng(1)
    n = 70  # more than one chunk of the kernel
    states = np.tile(dynamics.hover_state(P), (n, 1))
    states[:, 3:6] = rng.normal(size=(n, 3))
    q = rng.normal(size=(n, 4))
    states[:, 6:10] = q / np.linalg.norm(q, axis=1, keepdims=True)
    states[:, 10:13] = rng.normal(scale=5, size=(n, 3))
    states[:, 13:] = rng.uniform(0, P.omega_max, size=(n, 4))
    cmds = rng.uniform(0, P.omega_max, size=(n, 4))
    params = np.tile(P.replace(drag_xy=0.1, drag_z=0.05).as_array(), (n, 1))
    params[:, 0] *= rng.uniform(0.8, 1.2, n)
    expected = dynamics.integrate(states, cmds, params, 0.01, 4, motor)
    got = states.copy()
    _kernel.integrate(got, cmds, params, _kernel.step_settings(0.01, 4, motor), _kernel.still_air())
    np.testing.assert_allclose(got, expected, rtol=1e-12, atol=1e-12)


def test_mixer_matrix_is_eq_2_and_mix_agrees():
    m = dynamics.mixer_matrix(P)
    omega = np.array([100.0, 200.0, 250.0, 300.0])
    np.testing.assert_allclose(dynamics.mix(omega, P), m @ omega**2, rtol=1e-14)
    assert np.linalg.matrix_rank(m) == 4
