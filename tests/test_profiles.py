"""Robot profiles: loading, units, and errors that name the file and the key."""

from __future__ import annotations

import tomllib
from pathlib import Path

import numpy as np
import pytest

from ballbot_analysis import profiles
from ballbot_analysis.errors import ConfigError

SHIPPED = Path(__file__).resolve().parents[1] / "ballbot_analysis" / "profiles" / "robots"


def _write(tmp_path: Path, text: str, name: str = "robot.toml") -> Path:
    p = tmp_path / name
    p.write_text(text, encoding="utf-8")
    return p


def _simbot_text() -> str:
    return (SHIPPED / "simbot.toml").read_text(encoding="utf-8")


def test_shipped_profiles_load_by_name_and_path(simbot, ball_rider):
    assert simbot.name == "simbot" and ball_rider.name == "ball_rider"
    by_path = profiles.load(SHIPPED / "simbot.toml")
    assert by_path == simbot
    assert set(profiles.available()) >= {"simbot", "ball_rider"}


def test_unit_strings_convert_to_si(simbot):
    # the file says "3.0 deg/m" and "0.7 deg*s/m": pint must agree with numpy's deg2rad
    assert simbot.controller.station.kp == pytest.approx(np.deg2rad(3.0), rel=1e-12)
    assert simbot.controller.station.kd == pytest.approx(np.deg2rad(0.7), rel=1e-12)
    assert simbot.drive.elevation == pytest.approx(np.deg2rad(40.0), rel=1e-12)
    assert simbot.imu.gyro_noise == pytest.approx(np.deg2rad(0.05), rel=1e-12)
    raw = tomllib.loads(_simbot_text())
    raw["ball"]["radius"] = "10.13 cm"
    assert profiles.load_dict(raw).ball.radius == pytest.approx(0.1013, rel=1e-12)
    raw["ball"]["radius"] = 0.1013  # a bare number could be any unit: refused
    with pytest.raises(ConfigError, match=r"key 'ball\.radius': expected a quantity with a "
                                          r"unit, e\.g\. '0\.1013 m'"):
        profiles.load_dict(raw)
    raw["ball"]["radius"] = "0.1013"  # a number in a string is still bare
    with pytest.raises(ConfigError, match=r"key 'ball\.radius'.*bare number"):
        profiles.load_dict(raw)


def test_nominal_cpi_from_resolution_register(simbot):
    assert np.all(simbot.odometry.cpi() == 50 * 0x44)


def test_unknown_key_is_named(tmp_path):
    text = _simbot_text().replace("[body]\n", "[body]\ncolour = \"red\"\n")
    path = _write(tmp_path, text)
    with pytest.raises(ConfigError, match=r"robot\.toml.*\n.*key 'body\.colour': unknown key"):
        profiles.load(path)


def test_missing_key_is_named(tmp_path):
    text = _simbot_text().replace('mass = "41.975 kg"\n', "")
    with pytest.raises(ConfigError, match=r"key 'body\.mass': required key is missing"):
        profiles.load(_write(tmp_path, text))


def test_wrong_unit_is_named(tmp_path):
    text = _simbot_text().replace('mass = "41.975 kg"', 'mass = "41.975 m"')
    with pytest.raises(ConfigError, match=r"key 'body\.mass': expected a quantity in kg.*'m'"):
        profiles.load(_write(tmp_path, text))


def test_wrong_type_is_named(tmp_path):
    text = _simbot_text().replace("n_stators = 6", 'n_stators = "six"')
    with pytest.raises(ConfigError, match=r"key 'drive\.n_stators'"):
        profiles.load(_write(tmp_path, text))


def test_bad_sensor_geometry_is_named(tmp_path):
    text = _simbot_text().replace("y_axis = [0.0, -1.0, 0.0]", "y_axis = [1.0, 0.0, 0.0]")
    with pytest.raises(ConfigError, match=r"key 'odometry\.sensors\[0\]'.*tangent"):
        profiles.load(_write(tmp_path, text))


def test_bad_toml_and_missing_file(tmp_path):
    with pytest.raises(ConfigError, match="not valid TOML"):
        profiles.load(_write(tmp_path, "schema = \n"))
    with pytest.raises(ConfigError, match="no such file"):
        profiles.load(tmp_path / "nope.toml")
    with pytest.raises(ConfigError, match=r"not found by name.*simbot"):
        profiles.load("no_such_robot")


def test_user_profile_on_search_path(tmp_path, monkeypatch):
    _write(tmp_path, _simbot_text().replace('name = "simbot"', 'name = "mine"'), "mine.toml")
    monkeypatch.setenv(profiles.ENV_VAR, str(tmp_path))
    assert profiles.load("mine").name == "mine"


def test_the_common_unit_spellings_convert_as_pint_does(monkeypatch):
    """The quick conversions of the common spellings (no pint registry at start) give
    pint's floats bit for bit, for random values of every spelling and for every shipped
    profile as a whole; any other spelling still goes through pint."""
    import numpy as np

    from ballbot_analysis.profiles import units

    ureg = units._registry()
    rng = np.random.default_rng(1)
    for unit, spellings in units._FAST.items():
        for spelling in spellings:
            for v in [*rng.uniform(-500, 500, 200), 0.05, 45.0, 1e-3]:
                text = f"{float(v)!r} {spelling}"
                want = float(ureg.Quantity(text).to(unit).magnitude)
                assert units._fast(text, unit) == want, (text, unit)
    assert units._fast("1 kg*m**2", "kg*m**2") == 1.0
    assert units._fast("10cm", "m") is None and units._fast("1 inch", "m") is None
    assert units._fast("2 deg", "m") is None        # a wrong dimension: pint says why
    with pytest.raises(ValueError, match="dimension"):
        units.to_si("2 deg", "m")
    fast = {n: profiles.load(n).model_dump() for n in profiles.available()}
    monkeypatch.setattr(units, "_FAST", {})
    assert {n: profiles.load(n).model_dump() for n in profiles.available()} == fast
