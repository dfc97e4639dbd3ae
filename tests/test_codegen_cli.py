"""``catchme codegen``: the C folder it writes compiles on its own."""
import pytest

from catchme.codegen import build
from catchme.eval.cli import main


@pytest.mark.slow
def test_codegen_writes_a_self_contained_folder(tmp_path, capsys):
    out = tmp_path / "c"
    assert main(["codegen", "--out", str(out), "--problem", "test", "--iters", "30"]) == 0
    assert "cmqp.h" in capsys.readouterr().out
    for f in ("cmqp.h", "cmqp.c", "cmqp_data.c", "cmqp_data.h", "cmqp_gen.c", "cmqp_gen.h"):
        assert (out / f).exists()
    assert "#define CMQP_ITERS 30" in (out / "cmqp_data.h").read_text()
    build.run(["gcc", "-O1", "-std=c99", *build.WARN, *build.FLOAT, "-c", "cmqp.c", "cmqp_data.c"], cwd=out)


def test_help_lists_codegen(capsys):
    try:
        main(["--help"])
    except SystemExit:
        pass
    assert "codegen" in capsys.readouterr().out
