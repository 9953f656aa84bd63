"""Canonical ingest: formats agree, counts are conserved, bad input is named."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pandas as pd
import pytest
from helpers import omniwheel_text_log
from hypothesis import given, settings
from hypothesis import strategies as st
from rosfiles import rewrite_mcap

from ballbot_analysis import profiles, sim
from ballbot_analysis.errors import ConfigError, FormatError, InputError
from ballbot_analysis.io import read_csv, read_log, write_log
from ballbot_analysis.io.ingest.logs import align

ROOT = Path(__file__).resolve().parents[1]
SAMPLE = ROOT / "sample_data"
EXAMPLE = profiles.shipped_dir() / "omniwheel_text_example.toml"


@pytest.mark.parametrize("name", ["station_keeping_simbot.mcap", "station_keeping_simbot.bag",
                                  "station_keeping_simbot_ros2_sqlite3",
                                  "station_keeping_simbot_ros2_mcap",
                                  "station_keeping_simbot.parquet"])
def test_sample_data_in_every_format_equals_the_canonical_csv(name):
    ref = read_csv(SAMPLE / "station_keeping_simbot.csv")
    df = read_log(SAMPLE / name, "simbot")
    assert len(df) == len(ref)
    common = [c for c in df.columns if c in ref.columns and c != "mode"]
    assert len(common) >= 34
    for c in common:
        if c.startswith("mouse"):
            np.testing.assert_array_equal(df[c], ref[c])
            assert df[c].dtype == np.int64
        else:
            np.testing.assert_allclose(df[c], ref[c], rtol=0, atol=1e-12, err_msg=c)
    assert df.attrs["robot"] == "simbot" and len(df.attrs["sha256"]) == 64


def test_canonical_csv_needs_no_mapping(tmp_path):
    log = sim.simulate("balancing", "simbot", seed=1, duration=0.5)
    write_log(log, tmp_path / "x.csv", "csv")
    df = read_log(tmp_path / "x.csv", "ball_rider")  # even a profile that maps nothing
    np.testing.assert_array_equal(df["mouse1_y"], log["mouse1_y"])
    assert df.attrs["truth"]["params"]["m_b"] == pytest.approx(41.975)


@given(st.lists(st.floats(0.001, 0.1), min_size=1, max_size=50),
       st.lists(st.tuples(st.floats(-1.0, 6.0), st.integers(-500, 500)), min_size=0,
                max_size=200))
@settings(max_examples=150, deadline=None)
def test_count_totals_survive_any_tick_alignment(steps, samples):
    t_tick = np.cumsum(steps)
    t_src = np.sort(np.array([s[0] for s in samples], float))
    counts = np.array([s[1] for s in samples], np.int64)
    out, n_gap = align(counts, t_src, t_tick, "sum", 0.05)
    gap = np.isnan(out) if out.dtype.kind == "f" else np.zeros(out.size, bool)
    assert (out.dtype == np.int64) == (n_gap == 0) and gap.sum() == n_gap
    assert np.nansum(out) == counts.sum()  # a gap tick holds no sample: no count is lost
    # a tick is a gap only where the source's own stream has a gap around it, or past
    # the stream's end (by more than 0.75 of its step: the sample that would cover it
    # does not exist)
    d = np.diff(t_src)
    pos = d[d > 0]
    for k in np.nonzero(gap)[0]:
        before, after = t_src[t_src < t_tick[k]], t_src[t_src >= t_tick[k]]
        assert before.size
        if after.size:
            assert after[0] - before[-1] > 1.5 * np.median(pos)
        else:
            assert t_tick[k] - t_src[-1] > 0.75 * np.median(pos)
    out = np.where(gap, 0, out).astype(np.int64)
    # each sample inside the ticks lands in the tick whose interval (t_k-1, t_k] holds it
    inside = (t_src > t_tick[0]) & (t_src <= t_tick[-1])
    if inside.any():
        k = np.searchsorted(t_tick, t_src[inside], side="left")
        assert np.all(t_tick[k - 1] < t_src[inside]) and np.all(t_src[inside] <= t_tick[k])
        per_tick = np.zeros(t_tick.size, np.int64)
        np.add.at(per_tick, k, counts[inside])
        np.testing.assert_array_equal(out[1:-1], per_tick[1:-1])


def test_alignment_of_slower_topics_and_gaps(tmp_path):
    """Drop a second of torque messages: those ticks are NaN and reported, never filled."""
    log = sim.simulate("station-keeping", "simbot", seed=2, duration=3.0,
                       pushes=[{"t": 0.5, "duration": 0.5, "force": 10.0}])
    path = write_log(log, tmp_path / "a.mcap", "mcap")

    def keep(topic, m):
        t = (m.log_time - 1_700_000_000_000_000_000) / 1e9
        return not (topic == "/ballbot/torque_cmd" and 1.0 <= t < 2.0)

    holed = rewrite_mcap(path, tmp_path / "holed.mcap", keep=keep)
    df = read_log(holed, "simbot")
    hole = (df["t"] >= 1.0 + 0.06) & (df["t"] < 2.0 - 0.06)
    assert df.loc[hole, "tau_x"].isna().all()
    assert df.loc[~hole & ((df["t"] < 0.9) | (df["t"] > 2.1)), "tau_x"].notna().all()
    gap = [g for g in df.attrs["gaps"] if g.get("column") == "tau_x"]
    assert gap and gap[0]["ticks_without_sample"] > 150
    np.testing.assert_array_equal(df["mouse0_x"], log["mouse0_x"])  # counts untouched


def test_third_party_text_log_by_profile_only(tmp_path):
    truth = omniwheel_text_log(tmp_path / "run.txt", seed=5, duration=1.5)
    df = read_log(tmp_path / "run.txt", EXAMPLE)
    np.testing.assert_allclose(df["t"], truth["t"], atol=1e-9)
    np.testing.assert_allclose(df["lean_x"], truth["lean_x"], atol=1e-12)
    np.testing.assert_allclose(df["lean_y"], truth["lean_y"], atol=1e-12)  # sign flipped back
    for i in range(3):
        np.testing.assert_allclose(df[f"wheel{i}"], truth[f"wheel{i}"], atol=1e-12)
        np.testing.assert_allclose(df[f"u{i}"], truth[f"u{i}"], atol=1e-12)
    assert df["enabled"].iloc[-1] == 0 and df["enabled"].iloc[0] == 1  # not abort
    # no body torque in this robot's log: the wheel commands through the drive geometry
    # (G written out: row i is c_i x d_i, contact c_i and drive direction d_i of wheel i)
    a = np.deg2rad([0.0, 120.0, 240.0])
    z = np.deg2rad(45.0)
    c = np.c_[np.sin(z) * np.cos(a), np.sin(z) * np.sin(a), np.full(3, np.cos(z))]
    d = np.c_[-np.sin(a), np.cos(a), np.zeros(3)]
    u = np.column_stack([truth[f"u{i}"] for i in range(3)])
    np.testing.assert_allclose(df[["tau_x", "tau_y", "tau_z"]], u @ np.cross(c, d), atol=1e-12)
    assert df.attrs["torque_unit"] == "command" and "wheel commands" in df.attrs["torque_from"]
    shipped = read_log(ROOT / "tests" / "data" / "omniwheel_example_log.txt", EXAMPLE)
    assert len(shipped) == 201 and shipped.attrs["robot"] == "omniwheel_text_example"


def _mcap_of(tmp_path, log, name="x.mcap"):
    return write_log(log, tmp_path / name, "mcap")


@pytest.fixture(scope="module")
def base_log():
    return sim.simulate("balancing", "simbot", seed=3, duration=0.5)


def _stamps_changed(tmp_path, log, new_t, name="x.mcap"):
    """An MCAP whose header stamps are ``new_t`` while log time stays monotonic."""
    changed = log.copy()
    changed["t"] = new_t
    path = write_log(changed, tmp_path / f"raw_{name}", "mcap")
    per_tick = 7  # messages per tick (7 topics), in the order they were written
    return rewrite_mcap(path, tmp_path / name,
                        log_time=lambda i, m: 1_800_000_000_000_000_000 + i // per_tick * 5_000_000)


def test_non_monotonic_and_duplicate_stamps(tmp_path, base_log):
    t = base_log["t"].to_numpy().copy()
    t[50], t[51] = t[51], t[50]
    with pytest.raises(InputError, match=r"x\.mcap: topic '/imu/data'.*time goes backwards "
                                         r"at row 51"):
        read_log(_stamps_changed(tmp_path, base_log, t), "simbot")
    t = base_log["t"].to_numpy().copy()
    t[10] = t[9]
    with pytest.raises(InputError, match="duplicate time stamp at rows 9 and 10"):
        read_log(_stamps_changed(tmp_path, base_log, t, "d.mcap"), "simbot")
    log = base_log.copy()
    log.loc[30, "t"] = log.loc[29, "t"] - 0.001
    write_log(log, tmp_path / "n.csv", "csv")
    with pytest.raises(InputError, match=r"n\.csv: column 't': time goes backwards at row 30"):
        read_log(tmp_path / "n.csv", "simbot")


def test_clock_jump_backwards_is_named(tmp_path, base_log):
    t = base_log["t"].to_numpy().copy()
    t[60:] -= 0.2025  # the robot's clock was set back
    with pytest.raises(InputError, match=r"time goes backwards at row 60.*clock jump"):
        read_log(_stamps_changed(tmp_path, base_log, t), "simbot")


def test_nan_and_inf_are_named(tmp_path, base_log):
    log = base_log.copy()
    log.loc[20, "rate_y"] = np.inf
    with pytest.raises(InputError, match=r"'/imu/data'.*angular_velocity\.y.*rate_y.*NaN/inf.*"
                                         r"row 20"):
        read_log(_mcap_of(tmp_path, log), "simbot")
    log = base_log.copy()
    log.loc[7, "tau_x"] = np.inf
    path = tmp_path / "c.csv"
    write_log(log, path, "csv")
    with pytest.raises(InputError, match=r"c\.csv: column 'tau_x': value inf at row 7"):
        read_log(path, "simbot")
    # NaN (an empty cell) in a canonical table is a gap: kept as NaN and reported
    log.loc[7, "tau_x"] = np.nan
    write_log(log, path, "csv")
    back = read_log(path, "simbot")
    assert np.isnan(back["tau_x"].iloc[7]) and np.isfinite(back["tau_x"].drop(index=7)).all()
    assert {"column": "tau_x", "ticks_without_sample": 1, "first_row": 7} in back.attrs["gaps"]


def test_profile_maps_a_field_that_does_not_exist(tmp_path, base_log):
    text = (ROOT / "ballbot_analysis/profiles/robots/simbot.toml").read_text()
    text = text.replace('field = "angular_velocity.z"', 'field = "angular_velocity.zz"')
    prof = tmp_path / "p.toml"
    prof.write_text(text)
    with pytest.raises(ConfigError, match=r"p\.toml: key 'source\.map\[5\]' \(rate_z\).*no "
                                          r"field 'angular_velocity\.zz'.*close: "
                                          r"angular_velocity\.z"):
        read_log(SAMPLE / "station_keeping_simbot.mcap", profiles.load(prof))


def test_wrong_unit_in_a_source_map_is_a_profile_error(tmp_path):
    text = EXAMPLE.read_text().replace('field = "pitch_deg"\nunit = "deg"',
                                       'field = "pitch_deg"\nunit = "mm"')
    prof = tmp_path / "p.toml"
    prof.write_text(text)
    with pytest.raises(ConfigError, match=r"key 'source\.map\[0\]'.*lean_x.*rad.*mm"):
        profiles.load(prof)


def test_missing_topic_and_missing_column(tmp_path, base_log):
    with pytest.raises(InputError, match=r"test2\.bag: missing topic\(s\) .*/ballbot/mouse"):
        read_log(ROOT / "tests/data/robot_localization/test2.bag", "simbot")
    log = tmp_path / "t.txt"
    omniwheel_text_log(log, duration=0.2)
    log.write_text(log.read_text().replace("enc1", "encX"))
    with pytest.raises(InputError, match=r"t\.txt: no column 'enc1'.*close: encX"):
        read_log(log, EXAMPLE)


def test_text_log_defects(tmp_path):
    log = tmp_path / "t.txt"
    omniwheel_text_log(log, duration=0.2)
    lines = log.read_text().splitlines()
    bad = [*lines[:5], lines[5].replace(lines[5].split()[2], "oops", 1), *lines[6:]]
    log.write_text("\n".join(bad) + "\n")
    with pytest.raises(InputError, match=r"column 'roll_deg': non-numeric value 'oops'"):
        read_log(log, EXAMPLE)
    log.write_text(lines[0] + "\n" + lines[1] + "\n")
    with pytest.raises(InputError, match="header but no rows"):
        read_log(log, EXAMPLE)
    log.write_bytes(b"\x00\x01\x02garbage\xff\xfe")
    with pytest.raises((FormatError, InputError)):
        read_log(log, EXAMPLE)


def test_fractional_counts_are_rejected(tmp_path, base_log):
    log = base_log.copy()
    path = tmp_path / "c.csv"
    write_log(log, path, "csv")
    df = pd.read_csv(path)
    df["mouse0_x"] = df["mouse0_x"] + 0.5
    df.to_csv(path, index=False)
    with pytest.raises(InputError, match=r"mouse0_x.*integer count"):
        read_log(path, "simbot")


def test_inputs_are_never_modified(tmp_path):
    from ballbot_analysis.io.provenance.hashing import sha256_path

    names = ["station_keeping_simbot.bag", "station_keeping_simbot_ros2_sqlite3"]
    before = {n: sha256_path(SAMPLE / n) for n in names}
    for n in names:
        read_log(SAMPLE / n, "simbot")
    assert before == {n: sha256_path(SAMPLE / n) for n in names}


def test_messages_missing_from_a_count_topic_are_gaps_not_zeros(tmp_path):
    """60 mouse messages deleted from the middle of a db3: those ticks are NaN and
    reported, the torque of the same bag is untouched, and every remaining count is kept."""
    import shutil
    import sqlite3

    src = SAMPLE / "station_keeping_simbot_ros2_sqlite3"
    bag = tmp_path / "bag"
    shutil.copytree(src, bag)
    db = bag / "station_keeping_simbot_ros2_sqlite3.db3"
    full = read_log(bag, "simbot")
    con = sqlite3.connect(db)
    tid = con.execute("SELECT id FROM topics WHERE name = '/ballbot/mouse'").fetchone()[0]
    ids = [r[0] for r in con.execute("SELECT id FROM messages WHERE topic_id = ? ORDER BY "
                                     "timestamp LIMIT 60 OFFSET 200", (tid,))]
    con.execute(f"DELETE FROM messages WHERE id IN ({','.join('?' * len(ids))})", ids)
    con.commit()
    con.close()
    cut = read_log(bag, "simbot")
    gap = np.isnan(cut["mouse0_x"].to_numpy())
    assert gap.sum() == 60 and np.all(np.diff(np.nonzero(gap)[0]) == 1)
    gaps = [g for g in cut.attrs["gaps"] if g.get("column") == "mouse0_x"]
    assert gaps and gaps[0]["ticks_without_sample"] == 60
    for c in ("mouse0_x", "mouse2_y"):
        kept = ~np.isnan(cut[c].to_numpy())
        np.testing.assert_array_equal(cut[c].to_numpy()[kept], full[c].to_numpy()[kept])
    np.testing.assert_array_equal(cut["tau_x"], full["tau_x"])


@pytest.mark.parametrize("mounting", ['["30 deg", "2 deg", "-1.5 deg"]',
                                      "[[0.0, -1.0, 0.0], [1.0, 0.0, 0.0], [0.0, 0.0, 1.0]]"])
def test_an_imu_mounted_at_an_angle_is_rotated_into_the_body_frame(tmp_path, mounting):
    """The simulator's body-frame IMU signals are turned into what an IMU mounted at an
    angle would report (scipy, in the test); ingest with that mounting gives them back."""
    import tomllib

    from scipy.spatial.transform import Rotation

    log = sim.simulate("station-keeping", "simbot", seed=5, duration=2.0, noise=False,
                       pushes=[{"t": 0.5, "duration": 0.5, "force": 10.0}])
    raw = tomllib.loads(f"m = {mounting}")["m"]
    R_bi = (Rotation.from_matrix(raw) if isinstance(raw[0], list) else Rotation.from_euler(
        "ZYX", [float(a.split()[0]) for a in raw], degrees=True))
    # body orientation R = Rz(yaw) Ry(lean_x) Rx(-lean_y); the IMU's is R R_BI
    body = Rotation.from_euler("ZYX", np.column_stack([log["yaw"], log["lean_x"],
                                                       -log["lean_y"]]))
    imu_zyx = (body * R_bi).as_euler("ZYX")
    w_imu = R_bi.inv().apply(log[["rate_x", "rate_y", "rate_z"]].to_numpy(copy=True))
    seen = log.assign(yaw=imu_zyx[:, 0], lean_x=imu_zyx[:, 1], lean_y=-imu_zyx[:, 2],
                      rate_x=w_imu[:, 0], rate_y=w_imu[:, 1], rate_z=w_imu[:, 2])
    seen.attrs = dict(log.attrs)
    path = write_log(seen, tmp_path / "tilted.mcap", "mcap")
    text = (ROOT / "ballbot_analysis/profiles/robots/simbot.toml").read_text()
    prof = tmp_path / "tilted.toml"
    prof.write_text(text.replace('gyro_bias = "0.0 deg/s"',
                                 f'gyro_bias = "0.0 deg/s"\nmounting = {mounting}'))
    back = read_log(path, profiles.load(prof))
    for c in ("lean_x", "lean_y", "rate_x", "rate_y", "rate_z"):
        np.testing.assert_allclose(back[c], log[c], atol=1e-9, err_msg=c)
    np.testing.assert_allclose(np.unwrap(back["yaw"] - log["yaw"]), 0, atol=1e-9)
    # read without the mounting, the lean is visibly wrong
    plain = read_log(path, "simbot")
    assert np.abs(plain["lean_x"] - log["lean_x"]).max() > 1e-3


def test_canonical_time_starts_at_zero_with_its_offset_and_odd_units_are_warned(tmp_path):
    """A canonical CSV whose t starts at 1e9 s is shifted to start at 0, the start kept as
    time_offset_s; one whose steps are 5 ps (nanoseconds read as seconds) is warned."""
    log = sim.simulate("balancing", "simbot", duration=1.0, seed=1)
    late = log.assign(t=log["t"] + 1e9)
    late.attrs = log.attrs
    got = read_log(write_log(late, tmp_path / "late.csv", "csv"), "simbot")
    assert got["t"].iloc[0] == 0.0 and got.attrs["time_offset_s"] == 1e9
    np.testing.assert_allclose(got["t"].to_numpy(), log["t"].to_numpy(), atol=1e-6)
    tiny = log.assign(t=log["t"] * 1e-9)
    tiny.attrs = log.attrs
    got = read_log(write_log(tiny, tmp_path / "tiny.csv", "csv"), "simbot")
    assert any("is the time in another unit than seconds" in w
               for w in got.attrs["warnings"])


def test_a_canonical_csv_may_open_with_comment_lines(tmp_path):
    """'#' lines before the header are comments (the delimiter had been read from the
    comment, and the file refused as having no column 't')."""
    from ballbot_analysis.io.ingest.inspect import inspect_log

    log = sim.simulate("balancing", "simbot", duration=0.5, seed=2)
    plain = write_log(log, tmp_path / "plain.csv", "csv")
    noted = tmp_path / "noted.csv"
    noted.write_text("# recorded on the bench\n#\n" + plain.read_text())
    (tmp_path / "noted.csv.meta.json").write_text((tmp_path / "plain.csv.meta.json").read_text())
    a, b = read_log(plain, "simbot"), read_log(noted, "simbot")
    pd.testing.assert_frame_equal(a, b)
    assert inspect_log(noted)["columns"][0] == "t"
