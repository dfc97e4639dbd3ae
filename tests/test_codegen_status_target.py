"""Correct or flagged on the Cortex-M4F (QEMU netduinoplus2): a poisoning
sequence replayed on the ARM build gives the host build's flags and answers."""

import numpy as np
import pytest

from catchme.codegen import build, target
from catchme.codegen.emit import SolverSpec
from catchme.codegen.host import CSolver

#: QEMU runs of the Cortex-M4F builds: the full suite only.
pytestmark = pytest.mark.slow

pytestmark = pytest.mark.skipif(
    not build.have_arm(),
    reason="arm-none-eabi-gcc or qemu-system-arm missing "
    "(apt-get install gcc-arm-none-eabi libnewlib-arm-none-eabi qemu-system-arm)")

TOL = 1e-4  # ARM vs host float32, relative to 1 + |x|
INPUT_FIXED, COLD, MAY_BE_WRONG = 1, 32, 31


@pytest.fixture(scope="module")
def replay(tmp_path_factory):
    """A recorded focus flight with bad calls spliced in, through cmqp_solve
    ('r': q = 1e5, crossed bounds, an extreme in-range QP) and through
    cmqp_solve_params ('p': extreme and out-of-range parameter vectors)."""
    from catchme.codegen.mpc_source import mpc_problem
    from catchme.eval.studies.codegen_flights import record
    pr = mpc_problem()
    folder = tmp_path_factory.mktemp("cmqp_status_arm")
    cs = CSolver(SolverSpec(pr), folder=folder)
    params = record((("focus", 0),))[0][:120]
    rng = np.random.default_rng(5)
    q, l, u = (np.array(a) for a in pr.vectors(params))
    corner = pr.vectors(np.where(rng.uniform(size=pr.n_p) < 0.5, pr.p_lo, pr.p_hi))
    rq, rl, ru, rbad = [], [], [], []
    for i in range(len(params)):
        if i in (30, 60, 90):
            bq, bl, bu = q[i].copy(), l[i].copy(), u[i].copy()
            if i == 30:
                bq[:] = 1e5
            elif i == 60:
                bl, bu = u[i] + 1.0, l[i] - 1.0
            else:
                bq, bl, bu = corner
            rq.append(bq), rl.append(bl), ru.append(bu), rbad.append(True)
        rq.append(q[i]), rl.append(l[i]), ru.append(u[i]), rbad.append(False)
    pp, pbad = [], []
    for i in range(len(params)):
        if i in (20, 50, 80):
            pp.append(np.where(rng.uniform(size=pr.n_p) < 0.5, pr.p_lo, pr.p_hi)), pbad.append(True)
        if i in (35, 100):
            pp.append(params[i] + rng.normal(0, 3, pr.n_p) * (pr.p_hi - pr.p_lo)), pbad.append(True)
        pp.append(params[i]), pbad.append(False)
    rq, rl, ru, pp = (np.array(a) for a in (rq, rl, ru, pp))
    rbad, pbad = np.array(rbad), np.array(pbad)
    cs.reset()
    host = [cs.solve(rq[i], rl[i], ru[i]) for i in range(len(rq))]
    cs.reset()
    host_p = [cs.solve_params(p) for p in pp]
    target.write_instances(folder, rq, rl, ru, np.array([h[0] for h in host]), np.where(rbad, 1e30, TOL),
                           pp, np.array([h[0] for h in host_p]), np.where(pbad, 1e30, TOL))
    elf = target.build_cmqp_image(folder)
    return host, host_p, rbad, pbad, target.run_qemu(elf)


def test_poisoning_sequence_on_qemu_matches_the_host(replay):
    host, host_p, rbad, pbad, run = replay
    assert run.returncode == 0, run.output[-2000:]  # every x within TOL of the host's (finite on bad calls)
    for tag, ref, bad in (("r", host, rbad), ("p", host_p, pbad)):
        st, x, _ = run.select(tag)
        hs = np.array([h[1] for h in ref])
        assert len(st) == len(ref)
        assert np.array_equal(st[~bad], hs[~bad]), tag  # same flags on every valid call
        assert np.array_equal(st[bad] & INPUT_FIXED, hs[bad] & INPUT_FIXED)
        assert np.allclose(x[~bad], np.array([h[0] for h in ref])[~bad], atol=TOL, rtol=TOL)
        assert np.all(np.isfinite(x))
        after = np.flatnonzero(bad) + 1  # the call after each bad one starts cold or is flagged
        assert np.all((st[after] & (COLD | MAY_BE_WRONG)) != 0), tag
