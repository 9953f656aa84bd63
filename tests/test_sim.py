"""The closed-loop simulator against ground truth and independent integrators."""

from __future__ import annotations

import numpy as np
import pandas as pd
import pytest
from scipy.integrate import solve_ivp

from ballbot_analysis import sim
from ballbot_analysis.errors import ConfigError
from ballbot_analysis.model import PlanarParams, accelerations, energy
from ballbot_analysis.sim.plant import PlantBatch, rk4


def test_balancing_keeps_lean_small_with_noise(simbot):
    df = sim.simulate("balancing", simbot, seed=11, duration=30)
    lean = np.rad2deg(df[["true_lean_x", "true_lean_y"]].abs().to_numpy())
    assert df["t"].iloc[-1] == pytest.approx(30.0)
    assert lean.max() < 0.5
    assert lean[len(df) // 2:].max() < 0.2  # settled: noise-driven only
    assert df.attrs["truth"]["fall"] is None


@pytest.mark.slow
def test_station_keeping_returns_after_a_push(simbot):
    push = [{"t": 2.0, "duration": 2.0, "force": 10.0, "direction_deg": 0.0, "height": 0.5}]
    df = sim.simulate("station-keeping", simbot, seed=12, duration=75, pushes=push)
    r = np.hypot(df["true_x"], df["true_y"])
    assert r.max() > 0.1  # the push moved the robot
    assert r.iloc[-1] < 0.03  # and it came back
    f = df[["force_x", "force_y"]].to_numpy()
    on = np.abs(f[:, 0]) > 0
    assert df["t"][on].min() == pytest.approx(2.0) and on.sum() == 400


def test_fall_is_detected_with_its_time(simbot_params, simbot):
    df = sim.simulate("fall", simbot, seed=0, noise=False, initial_lean_deg=1.0)
    fall = df.attrs["truth"]["fall"]
    assert fall is not None and fall["plane"] == "x"
    # independent: integrate the free planar model to |phi| = 90° with an event
    ev = lambda _t, x: abs(x[1]) - np.pi / 2  # noqa: E731
    ev.terminal = True
    sol = solve_ivp(lambda _t, x: [x[2], x[3], *accelerations(simbot_params, x, 0.0)],
                    (0, 10), [0, np.deg2rad(1.0), 0, 0], events=ev, rtol=1e-11, atol=1e-12)
    assert fall["time"] == pytest.approx(sol.t_events[0][0], abs=2e-3)
    assert df["t"].iloc[-1] <= fall["time"] < df["t"].iloc[-1] + 1 / 200


def test_rk4_conserves_energy_and_converges(simbot_params):
    plant = PlantBatch.from_params(simbot_params, 1.5, 0.0)
    x0 = np.zeros((15, 1))
    x0[1], x0[2], x0[3] = 0.3, 0.5, -0.4
    z2, z1 = np.zeros((2, 1)), np.zeros(1)

    def drift(n_sub):
        x = x0.copy()
        for _ in range(200):
            x = rk4(plant, x, 1 / 200, n_sub, z2, z1, z2, z1)
        e = [energy(simbot_params, x0[[0, 1, 2, 3], 0]), energy(simbot_params, x[[0, 1, 2, 3], 0])]
        return abs(e[1] - e[0]) / abs(e[0])

    d1, d2 = drift(1), drift(2)
    assert d1 < 1e-7
    assert d2 < d1 / 10  # fourth order: ~16x per halving


def test_batch_agrees_with_adaptive_single_runs(simbot):
    base = PlanarParams.from_profile(simbot)
    plist = [base, base.scaled(m_b=1.2, l_b=0.9), base.scaled(I_b=0.8, r_w=1.01)]
    cpi = simbot.odometry.cpi()
    push = [{"t": 0.3, "duration": 0.5, "force": 10.0, "direction_deg": 30.0}]
    batch = sim.simulate_batch("station-keeping", simbot, plist, seed=1, duration=2.0,
                               noise=False, pushes=push, cpi_true=cpi)
    for i, p in enumerate(plist):
        single = sim.simulate("station-keeping", simbot, seed=1, duration=2.0, noise=False,
                              params=p.to_dict(), integrator="dop853", pushes=push,
                              cpi_true=cpi)
        lean = single[["true_lean_x", "true_lean_y"]].to_numpy()
        assert np.abs(batch.lean[i] - lean).max() < 1e-9
        assert np.abs(lean).max() > 1e-3  # the push did something


def test_same_seed_same_log_other_seed_other_log(simbot):
    a = sim.simulate("identification", simbot, seed=5, duration=1.0)
    b = sim.simulate("identification", simbot, seed=5, duration=1.0)
    c = sim.simulate("identification", simbot, seed=6, duration=1.0)
    pd.testing.assert_frame_equal(a, b)
    assert a.attrs == b.attrs
    assert not np.allclose(a["lean_x"], c["lean_x"])


def test_trajectory_reaches_goal(simbot):
    # true CPI = nominal: simbot's own sensors read 5 % short on one axis, and the robot
    # would stop where its odometry says the goal is
    df = sim.simulate("trajectory", simbot, seed=2, duration=14, goal=[0.7, 0.0],
                      cpi_true=simbot.odometry.cpi())
    end = df[["true_x", "true_y"]].iloc[-1].to_numpy()
    assert np.hypot(*(end - [0.7, 0.0])) < 0.05
    assert df["x_ref"].iloc[-1] == pytest.approx(0.7)
    assert df["lean_x_ref"].abs().max() > 0  # planned lean fed forward


def test_lqr_step_settles_at_the_reference(simbot, ball_rider):
    # true CPI = nominal: with a CPI error the robot would stop where its odometry says 0.2 m
    for prof, ctrl, cpi in ((simbot, "lqr", simbot.odometry.cpi()), (ball_rider, None, None)):
        df = sim.simulate("step", prof, seed=3, duration=15, noise=False, controller=ctrl,
                          step_m=0.2, cpi_true=cpi)
        assert df["true_x"].iloc[-1] == pytest.approx(0.2, abs=5e-3)


def test_ball_rider_logs_encoder_angles(ball_rider):
    df = sim.simulate("balancing", ball_rider, seed=4, duration=2)
    assert [c for c in df.columns if c.startswith("wheel")] == ["wheel0", "wheel1", "wheel2"]
    assert not any(c.startswith("mouse") for c in df.columns)
    assert np.rad2deg(df["true_lean_x"].abs().max()) < 1.0


def test_cpi_series_is_back_and_forth_along_the_facing_sensor(simbot):
    for i in range(3):
        df = sim.simulate("cpi-series", simbot, seed=i, facing_sensor=i, ref_distance=0.3,
                          strokes=4, noise=False, cpi_true=simbot.odometry.cpi())
        x, y = df["true_x"].to_numpy(), df["true_y"].to_numpy()
        assert np.ptp(x) == pytest.approx(0.3, abs=1e-12) and np.ptp(y) < 1e-12
        roll = np.array([df[f"mouse{j}_x"].abs().sum() for j in range(3)])
        # the facing sensor reads the full travel, the others half
        others = np.delete(roll, i)
        np.testing.assert_allclose(others / roll[i], 0.5, rtol=2e-3)
        assert df.attrs["truth"]["facing_sensor"] == i


def test_true_parameters_differ_from_profile_when_asked(simbot):
    df = sim.simulate("identification", simbot, seed=1, duration=0.5,
                      param_scale={"m_b": 1.25, "I_b": 0.75})
    truth = df.attrs["truth"]["params"]
    assert truth["m_b"] == pytest.approx(1.25 * simbot.body.mass)
    assert truth["I_b"] == pytest.approx(0.75 * simbot.body.inertia)


def test_bad_scenario_and_options_are_named(simbot):
    with pytest.raises(ConfigError, match=r"scenario 'dance'.*balancing"):
        sim.simulate("dance", simbot)
    with pytest.raises(ConfigError, match=r"unknown option.*wobble.*known: pushes"):
        sim.simulate("station-keeping", simbot, wobble=1)
    with pytest.raises(ConfigError, match="unknown parameter"):
        sim.simulate("balancing", simbot, param_scale={"mass": 2})
    with pytest.raises(ConfigError, match="no mouse sensors"):
        sim.simulate("cpi-series", "ball_rider")
    with pytest.raises(ConfigError, match="duration"):
        sim.simulate("balancing", simbot, duration=-1)


def test_batch_monte_carlo_reports_falls(simbot):
    base = PlanarParams.from_profile(simbot)
    res = sim.simulate_batch("fall", simbot, [base, base.scaled(l_b=2.0)], duration=3,
                             noise=False, initial_lean_deg=2.0)
    assert res.fallen.all() and res.fall_time[1] > res.fall_time[0]  # taller falls slower
    frame = res.to_frame()
    assert list(frame["fallen"]) == [True, True]
    fig = res.plot()
    assert "2 fell" in fig.axes[0].get_title()


def test_torque_and_stator_limits_hold_in_the_loop(simbot):
    from ballbot_analysis.motor import drive_from_profile

    df = sim.simulate("balancing", simbot, seed=1, duration=1.0, initial_lean_deg=3.0)
    tau = df[["tau_x", "tau_y", "tau_z"]].to_numpy()
    req = df[["true_tau_req_x", "true_tau_req_y", "true_tau_req_z"]].to_numpy()
    assert np.abs(req).max() > simbot.controller.torque_max  # the controller asked for more
    assert np.abs(tau).max() <= simbot.controller.torque_max + 1e-12
    forces = drive_from_profile(simbot).forces(tau)
    assert np.abs(forces).max() <= simbot.drive.force_max * (1 + 1e-12)


def test_initial_state_option(simbot):
    log = sim.simulate("station-keeping", simbot, seed=0, duration=0.1, noise=False,
                       pushes=[], initial_state={"lean_deg": [0.4, -0.2],
                                                 "lean_rate_deg_s": [1.0, 0.0]})
    np.testing.assert_allclose(np.rad2deg(log[["true_lean_x", "true_lean_y"]].iloc[0]),
                               [0.4, -0.2], atol=1e-12)
    assert log["true_dlean_x"].iloc[0] == pytest.approx(np.deg2rad(1.0))
    with pytest.raises(ConfigError, match="initial_state"):
        sim.simulate("balancing", simbot, duration=0.1, initial_state={"lean": [1, 2]})
    with pytest.raises(ConfigError, match=r"initial_state\.velocity"):
        sim.simulate("balancing", simbot, duration=0.1, initial_state={"velocity": [1]})


def test_a_batch_members_log_is_the_single_run(simbot):
    """A batch of one, every signal recorded, gives simulate()'s log; members of a larger
    batch share the scenario's inputs and carry their own plant and noise."""
    from ballbot_analysis.model import PlanarParams

    one = sim.simulate("identification", simbot, seed=7, duration=2.0)
    base = PlanarParams.from_profile(simbot)
    batch = sim.simulate_batch("identification", simbot, params=[base], seed=7, duration=2.0,
                               record=None)
    log = batch.log(0)
    pd.testing.assert_frame_equal(log, one)
    assert log.attrs["truth"] == one.attrs["truth"]
    assert log.attrs["batch_member"] == 0
    heavy = base.scaled(m_b=1.3)
    many = sim.simulate_batch("identification", simbot, params=[base, heavy, base], seed=7,
                              duration=2.0, record=None)
    logs = [many.log(i) for i in range(3)]
    assert logs[1].attrs["truth"]["params"]["m_b"] == pytest.approx(1.3 * base.m_b)
    assert not np.allclose(logs[0]["lean_x"], logs[2]["lean_x"])  # their own noise
    for other in logs[1:]:
        assert list(other.columns) == list(logs[0].columns)
    with pytest.raises(ConfigError, match="record=None"):
        sim.simulate_batch("balancing", simbot, size=1, duration=0.5).log(0)


def test_the_compiled_plant_and_the_numpy_plant_agree(simbot, monkeypatch):
    """The ``fast`` extra's kernel (numba) and the numpy path integrate the same tick to
    1e-12, over a batch of different robots with friction, pushes at a height, yaw torque
    and substeps; and a whole simulation gives the same log either way."""
    from dataclasses import replace

    from ballbot_analysis.model import kernels
    from ballbot_analysis.sim.plant import rk4_numpy

    pytest.importorskip("numba")
    assert kernels.enabled()
    base = PlanarParams.from_profile(simbot)
    plist = [base, base.scaled(m_b=1.3, l_b=0.8), base.scaled(I_b=0.7, r_w=1.05)]
    plist = [replace(p, mu_v=0.05 * i, mu_c=0.02 * i) for i, p in enumerate(plist)]
    plant = PlantBatch.from_params(plist, 1.5, 0.3)
    rng = np.random.default_rng(3)
    x = rng.normal(0, 0.3, (15, 3))
    torque, force = rng.normal(0, 2, (2, 3)), rng.normal(0, 10, (2, 3))
    tau_z, height = rng.normal(0, 1, 3), np.array([0.0, 0.4, 0.8])
    for n_sub in (1, 3):
        fast = rk4(plant, x, 1 / 200, n_sub, torque, tau_z, force, height)
        ref = rk4_numpy(plant, x, 1 / 200, n_sub, torque, tau_z, force, height)
        assert np.abs(fast - x).max() > 1e-3  # the tick moved the state
        np.testing.assert_allclose(fast, ref, rtol=1e-12, atol=1e-14)
    push = [{"t": 0.5, "duration": 0.5, "force": 12.0, "direction_deg": 60.0}]
    logs = {}
    for flag in ("always", "0"):
        monkeypatch.setenv(kernels.ENV, flag)
        assert kernels.enabled() is (flag == "always")
        logs[flag] = sim.simulate("station-keeping", simbot, seed=2, duration=2.0,
                                  pushes=push, cpi_true=simbot.odometry.cpi())
    a, b = logs["always"], logs["0"]
    assert list(a.columns) == list(b.columns)
    num = [c for c in a.columns if a[c].dtype.kind == "f"]
    for c in num:
        np.testing.assert_allclose(a[c], b[c], rtol=1e-12, atol=1e-12, err_msg=c)


def test_a_short_run_does_not_load_the_compiled_code(simbot, monkeypatch):
    """By default a run of fewer than COMPILED_MIN_TICKS ticks stays in numpy (loading
    numba's code costs more than it saves), a longer one is compiled, and
    ``BALLBOT_NUMBA=always`` compiles even a short one."""
    from ballbot_analysis.model import kernels
    from ballbot_analysis.sim import engine

    pytest.importorskip("numba")
    used = []
    real = engine._compiled_tick
    monkeypatch.setattr(engine, "_compiled_tick",
                        lambda *a: used.append(real(*a) is not None) or None)
    rate = simbot.controller.rate
    for flag, seconds, compiled in (("1", 1.0, False), ("always", 1.0, True),
                                    ("1", 1.05 * engine.COMPILED_MIN_TICKS / rate, True)):
        monkeypatch.setenv(kernels.ENV, flag)
        sim.simulate_batch("balancing", simbot, size=1, seed=1, duration=seconds,
                           noise=False)
        assert used.pop() is compiled, (flag, seconds)


_PUSH_HIGH = [{"t": 0.4, "duration": 0.4, "force": 15.0, "direction_deg": 60.0, "height": 0.4}]


@pytest.mark.parametrize("robot, controller, scenario, options", [
    ("simbot", "pid", "station-keeping", {"pushes": _PUSH_HIGH}),
    ("simbot", "lqr", "trajectory", {}),
    ("simbot", "lqr_reduced", "identification", {}),
    ("simbot", "pid", "fall", {}),
    ("ball_rider", "lqr_reduced", "balancing", {"yaw_rate_deg_s": 30.0}),
    ("ball_rider", "pid", "station-keeping", {"pushes": _PUSH_HIGH}),
])
def test_the_compiled_loop_and_the_numpy_loop_agree(robot, controller, scenario, options,
                                                    monkeypatch):
    """With numba the whole tick's sensing and control (IMU, mouse counts or wheel
    encoders, odometry and position estimates, PID/LQR/reduced LQR, torque and drive
    limits) runs compiled; every recorded signal of a batch of different robots (with
    noise, pushes at a height, yaw control, a fall) matches the numpy loop to 1e-12."""
    from ballbot_analysis.model import kernels
    from ballbot_analysis.profiles import load
    from ballbot_analysis.sim import engine

    pytest.importorskip("numba")
    prof = load(robot)
    base = PlanarParams.from_profile(prof)
    plist = [base, base.scaled(m_b=1.3, l_b=0.8), base.scaled(I_b=0.7, r_w=1.05)]
    runs = {}
    for flag in ("always", "0"):
        monkeypatch.setenv(kernels.ENV, flag)
        with monkeypatch.context() as m:
            if flag == "always":  # the compiled tick must be the one that runs
                m.setattr(engine, "_NumpyTick", None)
            runs[flag] = sim.simulate_batch(scenario, prof, plist, seed=5, duration=1.5,
                                            controller=controller, record=None, **options)
    fast, ref = runs["always"], runs["0"]
    assert set(fast.signals) == set(ref.signals) and len(fast.signals) == 11
    for name, a in fast.signals.items():
        b = ref.signals[name]
        assert a.dtype == b.dtype and a.shape == b.shape, name
        np.testing.assert_allclose(a, b, rtol=1e-12, atol=1e-12, err_msg=name)
    np.testing.assert_array_equal(fast.fallen, ref.fallen)
    np.testing.assert_allclose(fast.fall_time, ref.fall_time, rtol=1e-12)
    moved = np.abs(ref.signals["state"][:, -1, [1, 5]]).max()
    assert moved > (1.0 if scenario == "fall" else 1e-4)  # something happened
    if scenario == "fall":
        assert ref.fallen.all()


def test_per_member_pid_gains_in_a_batch_are_each_members_own(simbot, monkeypatch):
    """A batch with a PID gain set per member (how a tuner evaluates candidates) gives,
    member by member, what a batch of that member alone gives, compiled or in numpy,
    and the two paths agree."""
    from ballbot_analysis.model import kernels

    gains = [{"kp": 600.0, "kd": 40.0}, {"kp": 750.0}, {"kp": 900.0, "ki": 80.0,
                                                         "kp_s": 0.08, "kd_s": 0.02}]
    push = [{"t": 0.3, "duration": 0.3, "force": 12.0, "direction_deg": 20.0}]
    flags = ("always", "0") if kernels.kernel("rk4") is not None else ("0",)
    runs = {}
    for flag in flags:
        monkeypatch.setenv(kernels.ENV, flag)
        runs[flag] = sim.simulate_batch("station-keeping", simbot, size=3, seed=4,
                                        duration=1.5, gains=gains, pushes=push,
                                        noise=False, cpi_true=simbot.odometry.cpi())
        for i, g in enumerate(gains):
            alone = sim.simulate_batch("station-keeping", simbot, size=1, seed=4,
                                       duration=1.5, gains=[g], pushes=push, noise=False,
                                       cpi_true=simbot.odometry.cpi())
            np.testing.assert_allclose(runs[flag].signals["state"][i],
                                       alone.signals["state"][0], rtol=1e-12, atol=1e-13)
    lean = runs["0"].max_lean_deg()
    assert np.ptp(lean) > 0.01  # the gains made a difference
    if len(runs) == 2:
        np.testing.assert_allclose(runs["always"].signals["state"], runs["0"].signals["state"],
                                   rtol=1e-12, atol=1e-13)


def test_the_sensors_belong_to_the_robot_not_to_the_run(simbot):
    """Every seed of a robot has the same true CPIs (drawn from its name and unit, about
    cpi_spread off nominal); another unit is another robot; an explicit cpi_true wins."""
    from ballbot_analysis.sensors.mouse import robot_cpi

    cpis = {seed: np.array(sim.simulate("balancing", simbot, seed=seed, duration=0.5)
                           .attrs["truth"]["cpi_true"]) for seed in (0, 1, 7)}
    np.testing.assert_array_equal(cpis[0], cpis[1])
    np.testing.assert_array_equal(cpis[0], cpis[7])
    np.testing.assert_array_equal(cpis[0], robot_cpi(simbot))
    rel = cpis[0] / simbot.odometry.cpi() - 1
    assert 0.005 < np.std(rel) < 0.1  # cpi_spread 3 %: off nominal, by a few per cent
    other = simbot.model_copy(update={"mouse_noise": simbot.mouse_noise.model_copy(
        update={"unit": 1})})
    assert not np.allclose(robot_cpi(other), cpis[0])
    given = simbot.odometry.cpi() * 1.01
    log = sim.simulate("balancing", simbot, seed=0, duration=0.5, cpi_true=given)
    np.testing.assert_allclose(log.attrs["truth"]["cpi_true"], given)
