"""``catchme codegen --settings FILE``: the MPC's settings from TOML, the
solver and the app written for them, and the budget check on QEMU."""
from __future__ import annotations

import pytest

from catchme.codegen import budget, build


@pytest.mark.parametrize("text, match", [
    ("[cost]\nw_bogus = 1.0\n", "no field 'w_bogus'"),
    ("[model]\nhorizon = -1\n", "MpcSettings.model.horizon"),
    ("x = [\n", "not TOML"),
    ("[nonsense]\na = 1\n", "unknown key 'nonsense'"),
    ("cost = 3\n", r"\[cost\] must be a table"),
])
def test_bad_settings_are_one_line(tmp_path, text, match):
    f = tmp_path / "s.toml"
    f.write_text(text)
    with pytest.raises(budget.SettingsError, match=match) as e:
        budget.load_settings(f)
    assert "\n" not in str(e.value)


def test_settings_are_read_by_part(tmp_path):
    f = tmp_path / "s.toml"
    f.write_text("perception_rows = [1, 2, 3]\n[cost]\nw_poc = 30\n[model]\nhorizon = 12\n")
    s = budget.load_settings(f)
    assert s.cost.w_poc == 30.0 and s.model.horizon == 12 and s.perception_rows == (1, 2, 3)


@pytest.mark.parametrize("argv, match", [
    (["codegen", "--settings", "MISSING", "--out", "OUT"], "no such file"),
    (["codegen", "bench", "--settings", "S"], "goes with 'write', 'app' or 'bench --convergence'"),
    (["codegen", "app", "--backend", "thesis", "--settings", "S", "--out", "OUT"], "use --backend mpc"),
    (["codegen", "--settings", "S"], "--out DIR is required"),
])
def test_cli_settings_mistakes_exit_2_in_one_line(tmp_path, capsys, argv, match):
    from catchme.eval.cli import main
    argv = [str(tmp_path / a) if a in ("MISSING", "OUT") else a for a in argv]
    assert main(argv) == 2
    err = capsys.readouterr().err
    assert match in err and err.count("\n") == 1 and "Traceback" not in err


def _fake_check(fits):
    items = {"instructions worst": (263_900.0 if not fits else 240_000.0, 250_000, fits),
             "flash B": (60_000.0, 65_536, True), "static RAM B": (12_000.0, 16_384, True),
             "stack B": (1_500.0, 2_048, True)}
    row = {"instr_mean": 200_000.0, "instr_worst": items["instructions worst"][0], "instr_worst_adversarial": 1.0,
           "double_helpers": []}
    return {"row": row, "steps": 331, "recorded_steps": 300, "items": items, "fits": fits}


@pytest.mark.parametrize("fits, rc", [(True, 0), (False, 1)])
def test_cli_settings_reports_the_budget(tmp_path, capsys, monkeypatch, fits, rc):
    """The command's flow with the QEMU run replaced (the real run: the slow test below)."""
    from catchme.codegen import app
    from catchme.eval.cli import main
    from catchme.eval.data import recordings as R
    f = tmp_path / "s.toml"
    f.write_text("[cost]\nw_poc = 30.0\n")
    seen = {}
    monkeypatch.setattr(budget, "check", lambda mpc, *a, **k: seen.setdefault("mpc", mpc) and _fake_check(fits))
    monkeypatch.setattr(app, "write_app", lambda out, backend, **k: seen.update(backend=backend, app_mpc=k["mpc"])
                        or {"backend": backend, "sources": [], "stack": {"words": 1, "bytes": 4, "margin": 1.25},
                            "uld": None})
    monkeypatch.setattr(build, "have_arm", lambda: True)
    monkeypatch.setattr(R, "data_root", lambda: tmp_path)
    monkeypatch.setattr(R, "list_runs", lambda: [])
    assert main(["codegen", "app", "--settings", str(f), "--out", str(tmp_path / "a"), "--sensors", "none"]) == rc
    cap = capsys.readouterr()
    assert seen["backend"] == "mpc" and seen["app_mpc"].cost.w_poc == 30.0 == seen["mpc"].cost.w_poc
    assert "| instructions worst |" in cap.out
    if not fits:
        assert "do not fit the budget: instructions worst 263900 > 250000" in cap.err and cap.err.count("\n") == 1


@pytest.mark.slow
@pytest.mark.skipif(not build.have_arm(), reason="arm-none-eabi-gcc and qemu-system-arm needed")
def test_cli_settings_writes_and_checks(tmp_path, capsys):
    from catchme.eval.cli import main
    from catchme.eval.data import recordings as R
    if R.data_root() is None:
        pytest.skip("the recordings are needed (CATCHME_DATA or ../shared/data/matrix-tof-flights)")
    f = tmp_path / "s.toml"
    f.write_text("[cost]\nw_poc = 30.0\n")
    rc = main(["codegen", "--settings", str(f), "--out", str(tmp_path / "o"), "--sensors", "none",
               "--instances", "60"])
    out = capsys.readouterr().out
    assert rc in (0, 1)
    assert (tmp_path / "o" / "solver" / "cmqp_gen.c").is_file() and (tmp_path / "o" / "app" / "Makefile").is_file()
    assert "| flash B (step, solver and guard objects) |" in out and "instructions mean" in out
    assert "the safety layer's command at its loops' bounds" in out


def test_cli_convergence_settings_file_is_checked(tmp_path, capsys):
    """``bench --convergence --settings FILE``: a bad file fails in one line before any replay."""
    from catchme.eval.cli import main
    bad = tmp_path / "bad.toml"
    bad.write_text("[constraints]\nlayer_rows = 3\n")
    assert main(["codegen", "bench", "--convergence", "--settings", str(bad)]) != 0
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and "layer_rows" in err[0]


def test_layer_rows_preset_loads():
    from pathlib import Path

    from catchme.codegen import budget
    import catchme.mpc
    s = budget.load_settings(Path(catchme.mpc.__file__).parent / "presets" / "layer_rows.toml")
    assert s.constraints.layer_rows is True
