"""The vehicle family's scaling laws, actuator faults against closed forms, attitudes on SO(3)."""

import gymnasium as gym
import numpy as np
import pytest
from hypothesis import given
from hypothesis import strategies as st
from scipy import stats

import quad_env  # noqa: F401  (registers the ids)
from quad_env import QuadrotorParams, VehicleFamily
from quad_env.disturbances.family import LAWS
from quad_env.disturbances.faults import FAULT_KEYS, FaultModel, faulty_rows
from quad_env.sim import _kernel, dynamics
from quad_env.sim.params import NO_FAULT, TS
from quad_env.sim.presets import ZOO

NOMINAL = QuadrotorParams()


def _draws(family: VehicleFamily, n: int = 2000) -> list[QuadrotorParams]:
    rng = np.random.default_rng(7)
    return [family.draw(rng, NOMINAL, 0.0)[0] for _ in range(n)]


# -- the vehicle family -----------------------------------------------------------------------
def test_every_family_draw_hovers_below_70_percent_and_is_valid():
    for v in _draws(VehicleFamily()):
        assert v.hover_omega / v.omega_max <= 0.7  # thrust-to-weight ≥ 2.05
        assert 0.03 <= v.mass <= 2.5


def test_family_mass_is_log_uniform():
    lo, hi = 0.03, 2.5
    u = [np.log(v.mass / lo) / np.log(hi / lo) for v in _draws(VehicleFamily(mass=(lo, hi)))]
    assert stats.kstest(u, "uniform").pvalue > 1e-3


def test_family_laws_hold_exactly_without_spread():
    for v in _draws(VehicleFamily(spread=0.0), 200):
        m = v.mass
        assert v.L == pytest.approx(LAWS["L"][0] * m ** (1 / 3), rel=1e-12)  # arm ∝ m^⅓
        for axis in ("Ix", "Iy", "Iz"):  # inertia = c m L² ∝ m^(5/3)
            assert getattr(v, axis) == pytest.approx(LAWS[axis][0] * m * v.L**2, rel=1e-12)
        assert v.omega_max == pytest.approx(LAWS["omega_max"][0] * m ** (-1 / 6), rel=1e-12)
        assert v.motor_tau == pytest.approx(LAWS["motor_tau"][0] * m ** (1 / 6), rel=1e-12)
        assert v.kc / v.kt == pytest.approx(LAWS["kappa"][0] * v.L, rel=1e-12)
        tw = v.max_thrust / (m * v.g)
        assert 2.05 - 1e-12 <= tw <= 4.0 + 1e-12


def test_family_spread_stays_within_its_documented_band():
    spread = 0.5
    for v in _draws(VehicleFamily(spread=spread), 500):
        m = v.mass
        ratios = {
            "L": v.L / m ** (1 / 3),
            "Ix": v.Ix / (m * v.L**2),
            "motor_tau": v.motor_tau / m ** (1 / 6),
            "kappa": v.kc / v.kt / v.L,
        }
        for name, ratio in ratios.items():
            c, width = LAWS[name]
            assert abs(np.log(ratio / c)) <= spread * width + 1e-12, name


@given(
    st.lists(st.floats(-1.5, 1.5), min_size=8, max_size=8),  # mass, then the 7 laws
    st.floats(0.0, 1.0),
    st.floats(0.2, 2.0),
)
def test_family_place_inverts_the_draw(v, u_tw, spread):
    """place() recovers the spread positions a vehicle was built from (in and out of the band)."""
    family = VehicleFamily(mass=(0.05, 1.0), thrust_to_weight=(2.0, 4.0), spread=spread)
    mass = 0.05 * 20.0 ** ((v[0] + 1.0) / 2.0)  # log position v[0] in [0.05, 1] kg
    e = family._factors(np.array([*v[1:5], 0.0, *v[5:8]]))  # slot 4 is the T/W ratio
    e[4] = 2.0 + 2.0 * u_tw
    place = family.place(family.scaled(NOMINAL, mass, e))
    laws = ("L", "Ix", "Iy", "Iz", "omega_max", "kappa", "motor_tau")
    expected = {
        "mass": v[0],
        "thrust_to_weight": 2.0 * u_tw - 1.0,
        **dict(zip(laws, v[1:], strict=True)),
    }
    assert set(place) == set(expected)
    for name, want in expected.items():
        assert place[name] == pytest.approx(want, abs=1e-9), name


def test_family_contains_its_draws_and_tells_the_zoo_apart():
    family = VehicleFamily()
    assert all(family.contains(v) for v in _draws(family, 300))
    # the default thrust-to-weight range (2.05–4) leaves out three of the zoo: their own
    # T/W = 4 kt ω_max² / (m g) is 1.95 (Crazyflie), 1.86 (Iris) and 4.61 (racer)
    outside = {"crazyflie": -1.0, "iris": -1.0, "racer": 1.0}
    for name in ZOO:
        p = QuadrotorParams.preset(name)
        tw = 4.0 * p.kt * p.omega_max**2 / (p.mass * p.g)
        place = family.place(p)
        assert place["thrust_to_weight"] == pytest.approx(2.0 * (tw - 2.05) / 1.95 - 1.0)
        assert family.contains(p) == (name not in outside), name
        if name in outside:
            assert np.sign(place["thrust_to_weight"]) == outside[name]
            assert abs(place["thrust_to_weight"]) > 1.0
    wide = VehicleFamily(mass=(0.02, 3.0), thrust_to_weight=(1.7, 5.0), spread=1.3)
    assert all(wide.contains(QuadrotorParams.preset(name)) for name in ZOO)
    # the paper's vehicle is off the laws (a long arm for its inertia, slow rotors)
    assert not wide.contains(NOMINAL)
    # without spread the laws are exact: on them 0, off them ±inf
    exact = VehicleFamily(spread=0.0)
    on_law = exact.draw(np.random.default_rng(0), NOMINAL, 0.0)[0]
    assert exact.contains(on_law)
    assert exact.place(on_law.replace(L=on_law.L * 1.01))["L"] == np.inf


def test_family_laws_are_fitted_to_the_zoo():
    zoo = [QuadrotorParams.preset(name) for name in ZOO]
    masses = [p.mass for p in zoo]
    assert min(masses) <= 0.03 and max(masses) >= 2.0  # the zoo spans 30 g to 2 kg
    c, width = LAWS["L"]
    for p in zoo:  # spread 1 covers every zoo vehicle's deviation from the law
        assert abs(np.log(p.L / (c * p.mass ** (1 / 3)))) <= width + 1e-12


@pytest.mark.parametrize(
    ("kwargs", "match"),
    [
        ({"thrust_to_weight": (0.9, 2.0)}, "cannot hover"),
        ({"mass": (-1.0, 2.0)}, "mass"),
        ({"spread": -0.1}, "spread"),
    ],
)
def test_family_bad_input_says_what_is_wrong(kwargs, match):
    with pytest.raises(ValueError, match=match):
        VehicleFamily(**kwargs)


def test_family_through_gym_make_and_unknown_field():
    env = gym.make("quad_env/Hover-v1", randomize={"family": {"mass": (0.03, 2.5)}})
    masses = {env.reset(seed=s)[1]["vehicle"]["mass"] for s in range(5)}
    assert len(masses) == 5
    assert env.reset(seed=3)[1]["vehicle"] == env.reset(seed=3)[1]["vehicle"]
    with pytest.raises(ValueError, match="unknown field"):
        gym.make("quad_env/Hover-v1", randomize={"family": {"size": 1}})
    with pytest.raises(ValueError, match="alone"):
        gym.make("quad_env/Hover-v1", randomize={"family": {}, "mass": (0.9, 1.1)})


def test_a_mix_draws_each_member_as_often_as_its_weight_and_only_its_vehicles():
    # members told apart by their supports: masses within ±10 % of the paper's, or a fixed
    # inertia factor of 2 with the nominal mass
    mix = {"mix": [{"mass": (0.9, 1.1)}, {"Ix": (2.0, 2.0)}], "weights": [1, 3]}
    env = gym.make("quad_env/Hover-v1", randomize=mix)
    nominal, n, second = QuadrotorParams(), 2000, 0
    for seed in range(n):
        vehicle = env.reset(seed=seed)[1]["vehicle"]
        if vehicle["Ix"] == pytest.approx(2.0 * nominal.Ix):
            assert vehicle["mass"] == nominal.mass
            second += 1
        else:
            assert vehicle["Ix"] == nominal.Ix
            assert 0.9 * nominal.mass <= vehicle["mass"] <= 1.1 * nominal.mass
    # binomial: 3/4 of the draws, within 4 standard deviations
    assert abs(second - 0.75 * n) < 4 * np.sqrt(n * 0.75 * 0.25)
    assert env.reset(seed=3)[1]["vehicle"] == env.reset(seed=3)[1]["vehicle"]
    family = {"mix": [{"mass": (0.9, 1.1)}, {"family": {"mass": (0.03, 2.5)}}]}
    masses = [gym.make("quad_env/Hover-v1", randomize=family).reset(seed=s)[1]["vehicle"]["mass"]
              for s in range(200)]  # fmt: skip
    assert min(masses) < 0.1 and max(masses) > 1.5  # the family's share: of every size


@pytest.mark.parametrize(
    "mix, match",
    [
        ({"mix": [{"mass": (0.9, 1.1)}]}, "two or more"),
        ({"mix": [{"mass": (0.9, 1.1)}, {"mass": (1, 2)}], "weights": [1]}, "one per draw"),
        ({"mix": [{"mass": (0.9, 1.1)}, {"mass": (1, 2)}], "weights": [0, 0]}, "all be zero"),
        ({"mix": [{"mass": (0.9, 1.1)}, {"mas": (1, 2)}]}, r"mix\[1\].*unknown field"),
        ({"mix": [{"mass": (0.9, 1.1)}, None]}, "null"),
        ({"mix": [{"mass": (0.9, 1.1)}, {"mass": (1, 2)}], "weight": [1, 1]}, "unknown key"),
        ({"mix": [{"mass": (0.9, 1.1)}, {"mass": (1.0, 90.0)}]}, r"mix\[1\].*hover"),
    ],
)
def test_a_mix_that_is_not_one_says_what_is_wrong(mix, match):
    with pytest.raises(ValueError, match=match):
        gym.make("quad_env/Hover-v1", randomize=mix)


# -- actuator faults --------------------------------------------------------------------------
def _rows(n: int, eta: np.ndarray, com: np.ndarray, p: QuadrotorParams = NOMINAL) -> np.ndarray:
    rows = np.tile(np.concatenate([p.as_array(), NO_FAULT]), (n, 1))
    rows[:, 14:18], rows[:, 18:20] = eta, com
    return rows


@given(
    eta=st.lists(st.floats(0.3, 1.0), min_size=4, max_size=4),
    com=st.lists(st.floats(-0.05, 0.05), min_size=2, max_size=2),
)
def test_faulty_kernel_matches_the_numpy_dynamics(eta, com):
    rng = np.random.default_rng(0)
    state = np.tile(dynamics.hover_state(NOMINAL, 2.0), (3, 1))
    state[:, 10:13] = rng.normal(0.0, 2.0, (3, 3))
    rows = _rows(3, np.array(eta), np.array(com))
    cmd = state[:, 13:] * rng.uniform(0.7, 1.2, (3, 4))
    want = dynamics.integrate(state.copy(), cmd, rows, TS, 4, True)
    got = state.copy()
    _kernel.integrate(got, cmd, rows, _kernel.step_settings(TS, 4, True), _kernel.still_air())
    np.testing.assert_allclose(got, want, rtol=0, atol=1e-11)


@pytest.mark.parametrize("rotor", [1, 2, 3, 4])
def test_a_weak_rotor_gives_the_torque_of_eq_2(rotor):
    p, eta = NOMINAL, 0.7
    e = np.ones(4)
    e[rotor - 1] = eta
    state = dynamics.hover_state(p, 2.0)[None]
    # rotors at hover speed s = ω_h²: the lost thrust (1 − η) kt s of rotor i at (±L, ±L)
    s = p.hover_omega**2
    sign_x = [1, 1, -1, -1][rotor - 1]  # Γx = kt L (s1 + s2 − s3 − s4)
    sign_y = [-1, 1, 1, -1][rotor - 1]  # Γy = kt L (−s1 + s2 + s3 − s4)
    sign_z = [-1, 1, -1, 1][rotor - 1]  # Γz = kc (−s1 + s2 − s3 + s4)
    lost = (eta - 1.0) * s
    want = np.array(
        [sign_x * p.kt * p.L * lost / p.Ix, sign_y * p.kt * p.L * lost / p.Iy,
         sign_z * p.kc * lost / p.Iz]
    )  # fmt: skip
    h = 1e-4  # Ω(h) = Ω̇(0) h + O(h²) from rest
    got = state.copy()
    _kernel.integrate(
        got,
        state[:, 13:],
        _rows(1, e, np.zeros(2)),
        _kernel.step_settings(h, 1, False),
        _kernel.still_air(),
    )
    np.testing.assert_allclose(got[0, 10:13] / h, want, rtol=1e-3, atol=1e-9)


def test_a_centre_of_mass_offset_gives_the_thrust_torque_about_it():
    p, com = NOMINAL, np.array([0.02, -0.01])
    state = dynamics.hover_state(p, 2.0)[None]
    f = p.mass * p.g  # hover thrust acting at the body centre, about the offset centre of mass
    want = np.array([-com[1] * f / p.Ix, com[0] * f / p.Iy, 0.0])  # Γ = −δ × (0, 0, f)
    h = 1e-4
    got = state.copy()
    rows = _rows(1, np.ones(4), com)
    _kernel.integrate(
        got, state[:, 13:], rows, _kernel.step_settings(h, 1, False), _kernel.still_air()
    )
    # Ω̇z = 0 at h = 0; (J Ω) × Ω gives it O(h) by the end of the step
    np.testing.assert_allclose(got[0, 10:13] / h, want, rtol=1e-3, atol=1e-5)


def test_payload_rows_follow_the_parallel_axis_theorem():
    base = NOMINAL.as_array()[None]
    table = np.zeros((len(FAULT_KEYS), 1))
    table[FAULT_KEYS.index("rotor_efficiency")] = 1.0
    mp, r = 0.2, np.array([0.05, 0.0])
    table[FAULT_KEYS.index("payload_mass")] = mp
    table[FAULT_KEYS.index("payload_time")] = 1.0
    table[FAULT_KEYS.index("payload_x")] = r[0]
    before = faulty_rows(base, table, np.array([0.5]))[0]
    after = faulty_rows(base, table, np.array([1.0]))[0]
    np.testing.assert_array_equal(before[:14], base[0])
    m = NOMINAL.mass
    d = mp * r[0] / (m + mp)  # the combined centre of mass on x
    assert after[0] == pytest.approx(m + mp)
    assert after[18] == pytest.approx(d) and after[19] == 0.0
    assert after[1] == pytest.approx(NOMINAL.Ix)  # on the x axis: no arm about x
    assert after[2] == pytest.approx(NOMINAL.Iy + m * d**2 + mp * (r[0] - d) ** 2)


def test_battery_sag_lowers_the_rotor_speed_an_action_commands():
    env = gym.make("quad_env/Hover-v1", plant="ideal", faults={"battery_sag": (0.2, 0.2)},
                   max_tilt=0.0, max_rate=0.0)  # fmt: skip
    _, info = env.reset(seed=0)
    limit = info["fault"]["sag_time"]
    assert limit == pytest.approx(3.0)  # the registered 300-step time limit
    for _ in range(150):
        *_, info = env.step(np.ones(4))  # full command
    # the ideal plant's rotors turn at the command: ω_max (1 − 0.2 t/T) at the last step's t
    t = 149 * TS
    want = NOMINAL.omega_max * (1.0 - 0.2 * t / limit)
    np.testing.assert_allclose(info["state"][13:], want, rtol=1e-12)


def test_a_fault_changes_the_flight_and_not_the_observation():
    kw = {"max_tilt": 0.0, "max_rate": 0.0}
    plain = gym.make("quad_env/Hover-v1", **kw)
    faulty = gym.make("quad_env/Hover-v1", faults={"rotor_loss": (0.3, 0.3), "rotor": 2}, **kw)
    assert plain.observation_space == faulty.observation_space
    o1, i1 = plain.reset(seed=1)
    o2, i2 = faulty.reset(seed=1)
    np.testing.assert_array_equal(o1, o2)  # nothing of the fault is observed at the reset
    assert "fault" not in i1 and i2["fault"]["rotor"] == 2
    assert i2["fault"]["rotor_efficiency"] == pytest.approx(0.7)
    a = np.full(4, NOMINAL.hover_action, dtype=np.float32)
    for _ in range(20):
        o1, *_ = plain.step(a)
        o2, *_, i2 = faulty.step(a)
    assert o1.shape == o2.shape
    assert np.abs(o1 - o2).max() > 1e-3  # ... only the motion it causes
    assert set(i2["fault"]) == set(FAULT_KEYS)


def test_faults_are_drawn_after_everything_else():
    env_a = gym.make("quad_env/Flip-v1", randomize={"mass": (0.8, 1.2)})
    env_b = gym.make("quad_env/Flip-v1", randomize={"mass": (0.8, 1.2)},
                     faults={"rotor_loss": (0.0, 0.4)})  # fmt: skip
    for seed in range(3):  # the episode and the vehicle are the same draws with faults on
        oa, ia = env_a.reset(seed=seed)
        ob, ib = env_b.reset(seed=seed)
        np.testing.assert_array_equal(oa, ob)
        assert ia["vehicle"] == ib["vehicle"]


@pytest.mark.parametrize(
    ("kwargs", "match"),
    [
        ({"rotor_loss": (0.0, 1.5)}, "rotor_loss"),
        ({"rotor": 5, "rotor_loss": (0.1, 0.2)}, "rotor must be"),
        ({"payload_offset": -1.0}, "payload_offset"),
        ({"wobble": 1}, "unknown field"),
    ],
)
def test_fault_bad_input_says_what_is_wrong(kwargs, match):
    with pytest.raises(ValueError, match=match):
        FaultModel.coerce(kwargs)


# -- attitudes uniform on SO(3) ---------------------------------------------------------------
def test_uniform_attitude_draws_are_uniform_on_the_sphere():
    kw = {"attitude": "uniform", "max_tilt": np.pi, "max_rate": 10.0, "altitude": 10.0}
    venv = gym.make_vec("quad_env/Hover-v1", 2000, vectorization_mode="vector_entry_point", **kw)
    _, info = venv.reset(seed=0)
    q = info["state"][:, 6:10]
    # body z in the world: z component 1 − 2(qx² + qy²), uniform on [−1, 1] for uniform SO(3)
    z = 1.0 - 2.0 * (q[:, 1] ** 2 + q[:, 2] ** 2)
    assert stats.kstest(z, stats.uniform(-1, 2).cdf).pvalue > 1e-3
    assert np.abs(info["state"][:, 10:13]).max() <= 10.0
    with pytest.raises(ValueError, match="attitude must be one of"):
        gym.make("quad_env/Hover-v1", attitude="sphere")
