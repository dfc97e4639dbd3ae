"""``catchme fly``: the log format, the reader and its table on logs made by
the simulator in the same format, and the recording flow against a fake
cflib (the Crazyflie stubbed at the ground tool's boundary: no radio, no
drone)."""
from __future__ import annotations

import math

import numpy as np
import pytest

from catchme.eval.cli import fly
from catchme.eval.errors import UserError


@pytest.fixture(scope="module")
def sim_dir(tmp_path_factory):
    """A short simulated avoid-stop episode, as ``catchme sim --out`` writes it."""
    from catchme.eval.cli import main
    d = tmp_path_factory.mktemp("sim") / "ep"
    assert main(["sim", "--scenario", "avoid-stop", "--policy", "heuristic", "--duration", "8", "--no-gif",
                 "--out", str(d)]) == 0
    return d


def test_simulated_episode_in_the_log_format(sim_dir, tmp_path):
    cols, meta = fly.from_sim(sim_dir)
    fly.write_log(tmp_path / "sim.npz", cols, meta)
    back, meta2 = fly.read_log(tmp_path / "sim.npz")
    assert meta2["format"] == fly.FORMAT and meta2["source"] == "simulator"
    wanted = {c for spec in fly.LOG_BLOCKS.values() for c, _, _ in spec} | {"t"}
    assert wanted <= set(back)  # every column a real flight logs
    tr = np.load(sim_dir / "trajectory.npz")
    assert len(back["t"]) == len(tr["frame_t"])
    np.testing.assert_allclose(back["sp_vx"], tr["commands"][:, 0])


def test_the_table_of_a_simulated_flight(sim_dir, tmp_path):
    import json
    cols, meta = fly.from_sim(sim_dir)
    r = fly.flight_row(cols, meta)
    summary = json.loads((sim_dir / "summary.json").read_text())
    assert r["airborne_s"] == pytest.approx(8.0, abs=0.2)
    assert r["escapes"] >= 1 and r["escape_peak"] > 0.3  # avoid-stop: the drone backs away
    # the person's centre at the frame times: never closer than the simulator's own minimum
    assert r["separation_min"] >= summary["min_separation"] - 1e-6
    assert 0 < r["near_min"] < 4.0 and r["within_1m_s"] > 0
    text = fly.table([r])
    assert text.count("\n") == 2 and "| simulator |" in text


def test_nearest_zones():
    f = np.full((1, 4, 8, 8), np.nan)
    f[0, 1, 2, 5] = 0.8
    f[0, 1, 7, 7] = 0.5
    idx, rng = fly.nearest_zones(f)
    assert list(idx[0]) == [255, 63, 255, 255] and rng[0, 1] == 0.5 and math.isnan(rng[0, 0])


@pytest.mark.parametrize("content, match", [(None, "no such file"), (b"not a zip", "not a catchme fly log")])
def test_bad_logs_are_one_line(tmp_path, content, match):
    p = tmp_path / "x.npz"
    if content is not None:
        p.write_bytes(content)
    with pytest.raises(UserError, match=match):
        fly.read_log(p)


def test_a_foreign_npz_is_refused(tmp_path):
    np.savez(tmp_path / "y.npz", meta='{"format": "other"}', t=np.zeros(3))
    with pytest.raises(UserError, match="not a catchme-fly/1 log"):
        fly.read_log(tmp_path / "y.npz")


# ---- recording against a fake cflib ---------------------------------------

class FakeDrone:
    """The app as the ground sees it: parameters, and log blocks answering
    with the phase the arm parameter leads to (take-off, RUN, LAND, DONE)."""

    def __init__(self, has_app=True):
        self.calls, self.configs, self.t_ms, self.phase = [], [], 0, 0
        self.param = self
        self.log = self
        self.toc = type("Toc", (), {})()  # cflib: cf.param.toc.toc, group -> name -> element
        self.toc.toc = {"catchme": {"arm": 1, "height": 1, "policy": 1, "stop": 1}} if has_app else {}

    def set_value(self, name, value):
        self.calls.append((name, value))
        if name == "catchme.arm":
            self.phase = 2 if value == "1" else 5

    def add_config(self, lc):
        self.configs.append(lc)

    def tick(self):  # every 100 ms: one row per block
        self.t_ms += 100
        for lc in self.configs:
            data = {var: (self.phase if var == "catchme.phase" else 15 if var.endswith("live") else 0.1)
                    for var, _ in lc.variables}
            for cb in lc.cbs:
                cb(self.t_ms, data, lc)


def fake_libs(drone):
    class Crtp:
        @staticmethod
        def init_drivers():
            pass

    class LogConfig:
        def __init__(self, name, period_in_ms):
            self.name, self.variables, self.cbs = name, [], []
            self.data_received_cb = self

        def add_variable(self, var, typ):
            self.variables.append((var, typ))

        def add_callback(self, cb):
            self.cbs.append(cb)

        def start(self):
            pass

        def stop(self):
            pass

    class Sync:
        def __init__(self, uri, cf):
            self.cf = drone

        def __enter__(self):
            return self

        def __exit__(self, *a):
            return False

    return Crtp, (lambda rw_cache=None: drone), LogConfig, Sync


def test_record_flow(tmp_path):
    drone = FakeDrone()
    now = [0.0]

    def sleep(s):
        now[0] += s
        drone.tick()

    r = fly.record("radio://fake", tmp_path / "f.npz", duration=2.0, height=0.7, dry_run=True,
                   libs=fake_libs(drone), clock=lambda: now[0], sleep=sleep)
    names = [(k, v) for k, v in drone.calls]
    assert names[:3] == [("catchme.height", "0.7"), ("catchme.policy", "0"), ("catchme.stop", "0")]
    assert names[3] == ("catchme.arm", "1") and ("catchme.arm", "0") in names[4:]
    assert ("catchme.stop", "1") not in names
    cols, meta = fly.read_log(tmp_path / "f.npz")
    assert meta["source"] == "crazyflie" and r["rows"] == len(cols["t"]) > 10
    assert set(np.unique(cols["phase"])) <= {2, 5}
    row = fly.flight_row(cols, meta)
    assert row["last_phase"] == "DONE" and row["airborne_s"] == pytest.approx(2.0, abs=0.3)


def test_record_refuses_a_drone_without_the_app(tmp_path):
    with pytest.raises(UserError, match="does not run the catchme app"):
        fly.record("radio://fake", tmp_path / "f.npz", 1.0, 0.7, False, libs=fake_libs(FakeDrone(has_app=False)))


def test_log_blocks_fit_the_firmware():
    for name, spec in fly.LOG_BLOCKS.items():
        assert sum(fly.SIZES[t] for _, _, t in spec) <= 26, name


@pytest.mark.parametrize("argv, match", [
    (["fly", "record", "--out", "x.npz"], "record needs --uri"),
    (["fly", "record", "--uri", "radio://0/80/2M", "--out", "x.npz", "--height", "3"], "--height 3.0"),
    (["fly", "convert", "--out", "x.npz"], "convert needs one SIM_DIR"),
    (["fly", "report"], "report needs one or more"),
])
def test_cli_mistakes_are_one_line(capsys, argv, match):
    from catchme.eval.cli import main
    assert main(argv) == 2
    err = capsys.readouterr().err
    assert match in err and err.count("\n") == 1
