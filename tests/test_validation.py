"""Model validation: the planar models against a 3-D rigid-body model in MuJoCo."""

from __future__ import annotations

import json

import numpy as np
import pytest
from typer.testing import CliRunner

from ballbot_analysis import profiles
from ballbot_analysis.model import PlanarParams

mujoco = pytest.importorskip("mujoco")

from ballbot_analysis.validation import (  # noqa: E402
    CROSSINGS,
    MujocoPlant,
    compare,
    mjcf,
    scenarios,
)
from ballbot_analysis.validation.run import (  # noqa: E402
    TOLERANCE_PCT,
    closed_loop,
    validate_model,
)

ROBOTS = ("simbot", "ball_rider")


@pytest.fixture(scope="module", params=ROBOTS)
def robot(request):
    prof = profiles.load(request.param)
    return prof, compare(prof)


@pytest.mark.parametrize("name", ROBOTS)
def test_the_mjcf_has_the_profiles_masses_and_inertias(name):
    prof = profiles.load(name)
    p = PlanarParams.from_profile(prof)
    m = mujoco.MjModel.from_xml_string(mjcf(prof))
    body, ball = m.body("body").id, m.body("ball").id
    np.testing.assert_allclose(m.body_mass[[body, ball]], [p.m_b, p.m_w])
    np.testing.assert_allclose(m.body_inertia[body], [p.I_b, p.I_b, prof.body.inertia_z])
    np.testing.assert_allclose(m.body_inertia[ball], [p.I_w] * 3)
    np.testing.assert_allclose(m.body_ipos[body], [0, 0, p.l_b])  # COM up the body axis
    assert m.geom("ball").size[0] == pytest.approx(p.r_w)
    assert m.opt.gravity[2] == pytest.approx(-p.g)
    assert m.jnt_type[m.joint("drive").id] == mujoco.mjtJoint.mjJNT_BALL


def test_the_ball_rolls_without_slip_or_bounce():
    """Rolling at 0.5 m/s while leaning and driven: the contact point does not slide
    (its speed stays under 1 mm/s against the ball's 0.5 m/s) and the ball centre stays
    at its radius (no bounce, sinks < 0.5 mm)."""
    prof = profiles.load("simbot")
    plant = MujocoPlant(prof)
    plant.reset(lean=(0.01, -0.005), velocity=(0.5, -0.2))
    v = np.zeros(6)
    slip, height = [], []
    for k in range(200):
        plant.step(np.array([0.3 * np.sin(k / 20), 0.5, 0.0]), duration=0.005)
        mujoco.mj_objectVelocity(plant.model, plant.data, mujoco.mjtObj.mjOBJ_BODY,
                                 plant.ball, v, 0)
        slip.append(np.linalg.norm((v[3:] + np.cross(v[:3], [0, 0, -plant.r_w]))[:2]))
        height.append(plant.data.qpos[2])
    assert max(slip) < 1e-3
    assert np.abs(np.array(height) - plant.r_w).max() < 5e-4
    s = plant.state()
    # rolling: the ball centre's travel is r_w (theta + phi) in each plane
    np.testing.assert_allclose(s.position, plant.r_w * (s.theta + s.phi), atol=1e-12)


def test_single_plane_mujoco_follows_the_nonlinear_planar_model(robot):
    """In one plane the planar model leaves out nothing the 3-D model has but the
    contact's compliance and the integrators' error: MuJoCo's lean stays within the
    stated tolerance (0.1 %) of the nonlinear planar lean from 1° to 10°, and within
    0.1 % at every crossing up to 45°."""
    prof, out = robot
    for name in ("fall", "step", "push"):
        r = out[name]
        nl = r["nonlinear"]
        band = (np.abs(nl) >= np.deg2rad(1)) & (np.abs(nl) <= np.deg2rad(10))
        assert band.sum() > 10
        rel = 100 * np.abs(r["mujoco"][band] - nl[band]) / np.abs(nl[band])
        assert rel.max() < TOLERANCE_PCT, (prof.name, name, rel.max())
        assert [c["lean_deg"] for c in r["crossings"]] == list(CROSSINGS)
        for c in r["crossings"]:
            assert abs(c["err_mujoco_pct"]) < TOLERANCE_PCT, (prof.name, name, c)


def test_leaning_in_both_planes_couples_them(robot):
    """The planar models leave the planes' coupling out: falling toward 45° between the
    planes, the 3-D lean departs from the decoupled planar one, more the further it
    leans (well past the single-plane tolerance at 10°)."""
    _, out = robot
    errs = [abs(c["err_mujoco_pct"]) for c in out["fall-diagonal"]["crossings"]]
    assert errs[0] < errs[1] < errs[2]
    assert errs[1] > 5 * TOLERANCE_PCT


def test_the_linear_models_error_grows_with_the_square_of_the_lean(robot):
    """The linear model drops the terms of order phi^3 (sin, cos, centripetal), so its
    relative lean error grows like phi^2: about 4x from 5° to 10°, small at 5°, large at
    45°; the same in every scenario (the error is the lean's, not the input's)."""
    _, out = robot
    for name in ("fall", "step", "push"):
        e5, e10, e45 = (abs(c["err_linear_pct"]) for c in out[name]["crossings"])
        assert e5 < 0.5 and e45 > 5
        assert 3.0 < e10 / e5 < 5.0, (name, e10 / e5)


def _explicit_planar(p: PlanarParams, x: np.ndarray, T: float, F: float, h: float):
    """theta'', phi'' written out from the Euler–Lagrange equations (M q'' + C + G = Q
    with the push's generalised force), independently of the package's model code."""
    a, b, g, e = p.lumped()
    _, ph, _, dph = x
    c, s = np.cos(ph), np.sin(ph)
    M = np.array([[a, a + b * c], [a + b * c, a + g + 2 * b * c]])
    rhs = np.array([T + p.r_w * F + b * s * dph**2,
                    (p.r_w + h * c) * F + b * s * dph**2 + e * s])
    return np.linalg.solve(M, rhs)


@pytest.mark.parametrize("name", ["fall", "step", "push"])
def test_crossing_times_match_an_independent_integration(name):
    """The crossing times (the nonlinear planar lean reaching 5°, 10°, 45°) agree with
    a fixed-step RK4 of the equations written out here, to 0.2 ms."""
    prof = profiles.load("simbot")
    p = PlanarParams.from_profile(prof)
    sc = scenarios(prof)[name]
    out = compare(prof, which=(name,))[name]
    h = 1e-4
    x = np.array([0.0, sc.lean[0], 0.0, 0.0])
    t, found = 0.0, {}
    while len(found) < len(CROSSINGS) and t < 6:
        F, hh = 0.0, 0.0
        if sc.push is not None and sc.push[1] <= t < sc.push[1] + sc.push[2] - 1e-12:
            F, hh = sc.push[0], sc.push[3]
        elif sc.push is not None:
            hh = sc.push[3]

        def f(y, F=F, hh=hh):
            return np.r_[y[2:], _explicit_planar(p, y, sc.torque, F, hh)]

        k1 = f(x)
        k2 = f(x + h / 2 * k1)
        k3 = f(x + h / 2 * k2)
        k4 = f(x + h * k3)
        x_new = x + h / 6 * (k1 + 2 * k2 + 2 * k3 + k4)
        for deg in CROSSINGS:
            lim = np.deg2rad(deg)
            if deg not in found and abs(x[1]) < lim <= abs(x_new[1]):
                found[deg] = t + h * (lim - abs(x[1])) / (abs(x_new[1]) - abs(x[1]))
        x, t = x_new, t + h
    got = {c["lean_deg"]: c["t_s"] for c in out["crossings"]}
    assert set(got) == set(found) == set(CROSSINGS)
    for deg in CROSSINGS:
        assert got[deg] == pytest.approx(found[deg], abs=2e-4), deg


def test_the_controllers_that_balance_the_planar_model_balance_the_3d_one():
    """PID, LQR and reduced LQR, through the simulator's own sensing and control loop:
    on the 3-D model none falls, each returns after the push and reaches the goal of
    the move, and the peak lean and largest error match the planar runs to 2 %."""
    prof = profiles.load("simbot")
    metrics, logs = closed_loop(prof, duration_scale=0.5)
    assert set(metrics) == {"pid", "lqr", "lqr_reduced"}
    for ctl, cases in metrics.items():
        assert set(cases) == {"balance", "push", "move"}
        for name, c in cases.items():
            a, b = c["planar"], c["mujoco"]
            assert not a["fell"] and not b["fell"], (ctl, name)
            assert b["peak_lean_deg"] == pytest.approx(a["peak_lean_deg"], rel=0.02)
            assert b["max_error_m"] == pytest.approx(a["max_error_m"], rel=0.02, abs=1e-3)
            assert b["final_lean_deg"] < 1.0
        assert cases["push"]["mujoco"]["max_error_m"] > 0.05  # the push moved it
        planar, mj = logs[(ctl, "move")]
        assert mj["true_x"].iloc[-1] == pytest.approx(planar["true_x"].iloc[-1], abs=0.02)
        assert mj["true_x"].iloc[-1] > 0.5  # it moved toward the 0.7-m goal
    lqr = metrics["lqr"]
    assert lqr["balance"]["mujoco"]["settling_s"] is not None  # back upright


def test_validate_model_cli_writes_reproducible_outputs(tmp_path):
    from ballbot_analysis.cli import app

    runner = CliRunner()
    args = ["validate-model", "--robot", "simbot", "--controller", "lqr",
            "--duration-scale", "0.2", "--export-mjcf"]
    res = runner.invoke(app, [*args, "--out", str(tmp_path / "a")])
    assert res.exit_code == 0, res.output
    out = tmp_path / "a"
    names = {p.name for p in out.iterdir()}
    assert {"validation.json", "validation.html", "manifest.json", "simbot.xml",
            "open_loop_lean.png", "open_loop_error_relative.png",
            "open_loop_error_absolute.png", "closed_loop_lqr.png"} <= names
    data = json.loads((out / "validation.json").read_text())
    assert data["schema"] == "ballbot.validation/1"
    assert set(data["scenarios"]) >= {"fall", "step", "push"}
    row = data["scenarios"]["fall"]["crossings"][0]
    assert set(row) == {"lean_deg", "t_s", "err_linear_pct", "err_mujoco_pct"}
    assert row["lean_deg"] == 5
    assert set(data["closed_loop"]) == {"lqr"}
    man = json.loads((out / "manifest.json").read_text())
    assert man["command"] == "validate-model" and man["versions"]["mujoco"]
    assert set(man["outputs"]) == names
    # the exported MJCF loads and is the model the validation ran
    m = mujoco.MjModel.from_xml_path(str(out / "simbot.xml"))
    assert m.nbody == 3
    res = runner.invoke(app, [*args, "--out", str(tmp_path / "b")])
    assert res.exit_code == 0
    assert (tmp_path / "b" / "validation.json").read_bytes() == \
        (out / "validation.json").read_bytes()
    # a folder of someone else's files is not written into; bad options exit 2 with
    # the option named, and nothing is written
    other = tmp_path / "notes"
    other.mkdir()
    (other / "mine.txt").write_text("keep")
    res = runner.invoke(app, [*args, "--out", str(other)])
    assert res.exit_code == 2 and str(other) in res.output
    assert {p.name for p in other.iterdir()} == {"mine.txt"}
    res = runner.invoke(app, ["validate-model", "--robot", "simbot", "--out",
                              str(tmp_path / "c"), "--controller", "mpc"])
    assert res.exit_code == 2 and "--controller" in res.output and "mpc" in res.output
    assert not (tmp_path / "c").exists()
    res = runner.invoke(app, ["validate-model", "--robot", "simbot", "--out",
                              str(tmp_path / "d"), "--duration-scale", "0"])
    assert res.exit_code == 2 and "--duration-scale" in res.output


def test_open_loop_only_validation_from_the_api(tmp_path):
    v = validate_model(profiles.load("ball_rider"), closed=False)
    files = v.save(tmp_path / "v")
    assert "validation.json" in files and not any("closed_loop" in f for f in files)
    assert v.to_dict()["closed_loop"] == {}


def test_a_missing_mujoco_is_a_clear_error(monkeypatch):
    import builtins

    from ballbot_analysis.errors import ConfigError
    from ballbot_analysis.validation import plant as plant_mod

    real = builtins.__import__

    def no_mujoco(name, *a, **kw):
        if name == "mujoco":
            raise ImportError("No module named 'mujoco'")
        return real(name, *a, **kw)

    monkeypatch.setattr(builtins, "__import__", no_mujoco)
    with pytest.raises(ConfigError, match=r"pip install 'ballbot-analysis\[mujoco\]'"):
        plant_mod.MujocoPlant(profiles.load("simbot"))
