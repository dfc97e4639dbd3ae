"""The generated solver cross-compiled for the Cortex-M4F and run on QEMU's
netduinoplus2 (STM32F405): same results as the host build, no double."""
import numpy as np
import pytest

from catchme.codegen import build, target
from catchme.codegen.emit import SolverSpec
from catchme.codegen.host import CSolver
from catchme.codegen.problem import sample_problem

#: QEMU runs of the Cortex-M4F builds: the full suite only.
pytestmark = pytest.mark.slow

pytestmark = pytest.mark.skipif(
    not build.have_arm(),
    reason="arm-none-eabi-gcc or qemu-system-arm missing "
    "(apt-get install gcc-arm-none-eabi libnewlib-arm-none-eabi qemu-system-arm)")

TOL = 1e-4  # ARM vs host float32, relative to 1 + |x|


def bad_instances(pr, rng, k):
    """(q, l, u) with NaN, infinities and huge values sprinkled in."""
    q, l, u = (np.array(a) for a in pr.vectors(pr.sample(rng, k)))
    for a in (q, l, u):
        for row in a:
            row[rng.choice(row.size, 3, replace=False)] = rng.choice([np.nan, np.inf, -np.inf, 1e12, -1e12], 3)
    return q, l, u


@pytest.fixture(scope="module")
def image(tmp_path_factory):
    folder = tmp_path_factory.mktemp("cmqp_arm")
    pr = sample_problem()
    cs = CSolver(SolverSpec(pr, iters=25), folder=folder)
    rng = np.random.default_rng(11)
    q, l, u = pr.vectors(pr.sample(rng, 40))
    bq, bl, bu = bad_instances(pr, rng, 10)
    q, l, u = np.vstack([q, bq]), np.vstack([l, bl]), np.vstack([u, bu])
    params = pr.sample(rng, 8)
    params[4:, [0, 2, 7]] = [np.nan, np.inf, -1e9]
    cs.reset()
    host = [cs.solve(q[i], l[i], u[i]) for i in range(len(q))]
    cs.reset()
    host_p = [cs.solve_params(p) for p in params]
    # Bad inputs: only finite and flagged (their iterates amplify rounding).
    tol = np.r_[np.full(40, TOL), np.full(10, 1e30)]
    tol_p = np.r_[np.full(4, TOL), np.full(4, 1e30)]
    target.write_instances(folder, q, l, u, np.array([h[0] for h in host]), tol,
                           params, np.array([h[0] for h in host_p]), tol_p)
    elf = target.build_cmqp_image(folder)
    return folder, elf, host, host_p, target.run_qemu(elf)


def test_no_double_precision_helpers(image):
    _, elf, *_ = image
    assert build.check_no_double(elf) == []


def test_results_match_the_host_build(image):
    _, _, host, host_p, run = image
    assert run.returncode == 0, run.output[-2000:]
    st, x, ins = run.select("r")
    assert len(st) == len(host)
    assert np.array_equal(st[:40], [h[1] for h in host[:40]])
    assert np.allclose(x[:40], [h[0] for h in host[:40]], atol=TOL, rtol=TOL)
    st_p, x_p, _ = run.select("p")
    assert np.array_equal(st_p[:4], [h[1] for h in host_p[:4]])
    box = np.tile([1.5, 1.5, 3.5], 10)  # the sample QP's command box
    assert np.all(np.abs(np.vstack([x, x_p])) <= box * (1 + 1e-6))
    assert np.all(np.isfinite(x)) and np.all(np.isfinite(x_p))
    assert np.all(st[40:] & 1) and np.all(st_p[4:] & 1)  # bad inputs flagged
    assert 5e3 < ins.mean() < 1e6


def test_memory_report(image):
    folder, elf, *_ = image
    mem = target.memory(folder, elf, ("cmqp_solve", "cmqp_gen_f0"))
    assert mem["stack"] > 0 and mem["bss"] < 16 * 1024



@pytest.fixture(scope="module")
def mpc_image(tmp_path_factory):
    """The MPC's solver on QEMU, fed 100 frames recorded from a simulated
    flight through ``cmqp_solve_params`` in order (warm starts chain as
    flown), then bad parameter vectors and bad (q, l, u)."""
    from catchme.codegen.mpc_source import mpc_problem
    from catchme.eval.studies.codegen_flights import record
    folder = tmp_path_factory.mktemp("cmqp_mpc_arm")
    pr = mpc_problem()
    cs = CSolver(SolverSpec(pr), folder=folder)
    params = record((("avoid-wall", 0),))[0][:100]
    rng = np.random.default_rng(12)
    bad = params[rng.choice(len(params), 6, replace=False)].copy()
    for row in bad:
        row[rng.choice(row.size, 5, replace=False)] = rng.choice([np.nan, np.inf, -np.inf, 1e12, -5.0], 5)
    allp = np.vstack([params, bad])
    q, l, u = pr.vectors(params[:4])
    bq, bl, bu = bad_instances(pr, rng, 4)
    q, l, u = np.vstack([q, bq]), np.vstack([l, bl]), np.vstack([u, bu])
    cs.reset()
    host = [cs.solve(q[i], l[i], u[i]) for i in range(len(q))]
    cs.reset()
    host_p = [cs.solve_params(p) for p in allp]
    target.write_instances(folder, q, l, u, np.array([h[0] for h in host]), np.r_[np.full(4, TOL), np.full(4, 1e30)],
                           allp, np.array([h[0] for h in host_p]), np.r_[np.full(100, TOL), np.full(6, 1e30)])
    elf = target.build_cmqp_image(folder)
    return pr, host, host_p, target.run_qemu(elf)


def test_mpc_recorded_flight_matches_host_on_qemu(mpc_image):
    pr, host, host_p, run = mpc_image
    assert run.returncode == 0, run.output[-2000:]
    st_p, x_p, ins_p = run.select("p")
    assert np.array_equal(st_p[:100], [h[1] for h in host_p[:100]])
    assert np.allclose(x_p[:100], [h[0] for h in host_p[:100]], atol=TOL, rtol=TOL)
    st, x, _ = run.select("r")
    from catchme.mpc.settings import MpcSettings
    s = MpcSettings()
    umax = np.tile([s.model.max_speed, s.model.max_speed, s.model.max_yaw_rate], s.model.horizon)
    for xs in (x, x_p):
        assert np.all(np.isfinite(xs))
        assert np.all(np.abs(xs[:, :umax.size]) <= umax * (1 + 1e-6))
    assert np.all(st[4:] & 1) and np.all(st_p[100:] & 1)  # bad inputs flagged
    assert ins_p[:100].max() < 1e6
