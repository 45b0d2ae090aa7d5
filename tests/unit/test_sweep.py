"""adaptctl.studies.sweep (issue 12): grids x draws, one build, the same numbers as runs done
one by one, the same table on a Dask cluster, diverging and invalid runs recorded."""

import math

import numpy as np
import pytest

from adaptctl.errors import ParameterError
from adaptctl.scenarios import get, summarize
from adaptctl.studies.sweep import Distribution, SweepDefinition, parse_distribution, sweep

SC = "khalil-ex1-unknown"
FAST = {"T": "10", "dt_save": "0.01"}  # the last-10-s window is then the whole run
OMEGA = {"a": "uniform(-1.9,1.9)", "c": "uniform(1.1,2.9)"}  # Example 1, slide 26


@pytest.fixture(scope="module")
def omega_sweep():
    return sweep(SC, random=OMEGA, n=24, seed=7, overrides=FAST, progress=False)


def test_distribution_parser_is_strict():
    assert parse_distribution("uniform(-1.9, 1.9)") == Distribution("uniform", -1.9, 1.9)
    assert parse_distribution(" normal( 0 ,1e-2 ) ") == Distribution("normal", 0.0, 0.01)
    for bad in ("uniform(1,)", "uniform(2,1)", "normal(0,-1)", "normal(0,0)",
                "__import__('os').system('true')", "uniform(1,2)+1", "beta(1,2)",
                "uniform(1,2", "uniform(nan,1)", "uniform(1;2)", ""):
        with pytest.raises(ParameterError):
            parse_distribution(bad)


def test_runs_are_the_grid_product_times_draws_from_seed_and_index():
    d = SweepDefinition("x", "output", 3, 2, grids=(("g", (1.0, 2.0)), ("h", (5.0, 6.0, 7.0))),
                        randoms=(("a", Distribution("uniform", -1, 1)),
                                 ("b", Distribution("normal", 0, 2))))
    assert d.n_runs == 12
    for r in range(12):
        p = d.point(r)
        gp = r // 2  # grid point; the last grid varies fastest
        assert (p["g"], p["h"]) == ((1.0, 2.0)[gp // 3], (5.0, 6.0, 7.0)[gp % 3])
        rng = np.random.default_rng([3, r])
        assert p["a"] == rng.uniform(-1, 1) and p["b"] == rng.normal(0, 2)


def test_sweep_agrees_with_the_same_runs_done_one_by_one(omega_sweep):
    t = omega_sweep.table
    assert t.column("run").to_pylist() == list(range(24))
    assert set(t.column("status").to_pylist()) == {"ok"}
    a, c = omega_sweep.column("a"), omega_sweep.column("c")
    assert np.all((-1.9 <= a) & (a <= 1.9) & (1.1 <= c) & (c <= 2.9))
    sc = get(SC)
    for r in (0, 5, 17, 23):  # each rebuilt from scratch, trajectory recorded, summarized
        res, setup, values = sc.run({**FAST, "a": a[r], "c": c[r]})
        s = summarize(res, setup, values)
        row = {k: v[r].as_py() for k, v in zip(t.column_names, t.columns)}
        assert row["rms_error_last_10s"] == pytest.approx(s["rms_error_last_10s"], rel=1e-12)
        assert row["max_error_last_10s"] == pytest.approx(s["max_error_last_10s"], rel=1e-12)
        assert row["max_abs_u"] == pytest.approx(s["max_abs_u"], rel=1e-12)
        for k in ("a", "c"):
            assert row[f"theta_hat.{k}"] == s["final_estimates"][k]
            assert row[f"theta_err.{k}"] == s["final_estimates"][k] - values[k]
        assert row["steps"] == res.stats["steps"]


def test_a_1000_run_sweep_agrees_with_every_run_done_one_by_one():
    # issue 12, item 7: every one of 1000 rows against its own simulate call, the draw
    # re-made from the seed and the run index, the loop's parameters set by name
    from adaptctl.sim import simulate
    from adaptctl.studies.sweep import _reductions

    over = {"T": "5", "dt_save": "0.01"}
    res = sweep(SC, random=OMEGA, n=1000, seed=3, overrides=over, progress=False)
    t = res.table
    assert t.column("run").to_pylist() == list(range(1000))
    assert set(t.column("status").to_pylist()) == {"ok"}
    setup, _ = get(SC).build(over)
    loop = setup.loop
    reds = _reductions(loop, 5.0, get(SC), setup.theta_true)
    cols = {k: t.column(k).to_numpy() for k in ("a", "c", "max_error_last_10s",
                                                  "integral_abs_error", "theta_hat.a",
                                                  "theta_hat.c", "steps")}
    ia, ic = loop.state_index("theta_hat.a"), loop.state_index("theta_hat.c")
    for r in range(1000):
        rng = np.random.default_rng([3, r])
        a, c = rng.uniform(-1.9, 1.9), rng.uniform(1.1, 2.9)
        assert (cols["a"][r], cols["c"][r]) == (a, c)
        one = simulate(loop, 5.0, dt_save=0.01, method=setup.method, rtol=setup.rtol,
                       atol=setup.atol, params=loop.params(**{"plant.a": a, "plant.c": c}),
                       record="none", reductions=reds)
        assert one.reductions["max_abs_e"] == cols["max_error_last_10s"][r]
        assert one.reductions["integral_abs_error"] == cols["integral_abs_error"][r]
        assert one.final_state[ia] == cols["theta_hat.a"][r]
        assert one.final_state[ic] == cols["theta_hat.c"][r]
        assert one.stats["steps"] == cols["steps"][r]


def test_draws_over_omega_build_the_scenario_once(omega_sweep, monkeypatch):
    # the Omega draws change only plant.a / plant.c of one built loop: no rebuild at all
    from adaptctl.scenarios.base import Scenario

    calls = []
    real = Scenario.build

    def counting(self, *args, **kw):
        calls.append(1)
        return real(self, *args, **kw)

    monkeypatch.setattr(Scenario, "build", counting)
    res = sweep(SC, random=OMEGA, n=6, seed=7, overrides=FAST, progress=False)
    assert len(calls) == 1  # the base design only
    assert res.table.equals(omega_sweep.table.slice(0, 6))


def test_design_parameters_are_grouped_one_build_each():
    res = sweep(SC, grid={"gamma": [5, 20]}, random={"a": "uniform(-1,1)"}, n=3,
                overrides=FAST, progress=False)
    assert res.table.column("gamma").to_pylist() == [5.0] * 3 + [20.0] * 3
    sc = get(SC)
    for r in (1, 4):  # gamma changes the law's gain: the rebuilt run gives the same numbers
        g, a = res.column("gamma")[r], res.column("a")[r]
        res1, setup, values = sc.run({**FAST, "gamma": g, "a": a})
        s = summarize(res1, setup, values)
        assert res.column("theta_hat.a")[r] == s["final_estimates"]["a"]
        assert res.column("rms_error_last_10s")[r] == pytest.approx(
            s["rms_error_last_10s"], rel=1e-12)


def test_diverging_and_invalid_draws_are_recorded_and_the_study_goes_on():
    # plant.a = -60 (y'' = 60 y' + c u, u saturated at 10.1) leaves every bound; a true c
    # outside Omega is refused per run, as the single run refuses it (slide 26)
    res = sweep(SC, grid={"plant.a": [-1.0, -60.0]}, random={"c": "uniform(0.5,3.5)"}, n=8,
                seed=1, overrides=FAST, progress=False)
    st = res.table.column("status").to_pylist()
    c = res.column("c")
    pa_ = res.column("plant.a")
    assert len(st) == 16
    outside = (c < 1.1) | (c > 2.9)
    assert outside.any() and (~outside).any()
    for i in range(16):
        if outside[i]:
            assert st[i] == "invalid"
            assert "Omega" in res.table.column("message")[i].as_py()
            assert math.isnan(res.column("rms_error_last_10s")[i])
        elif pa_[i] == -60.0:
            assert st[i] not in ("ok", "invalid"), st[i]
        else:
            assert st[i] == "ok"
    assert res.failures == int(outside.sum() + ((~outside) & (pa_ == -60.0)).sum())


def test_bad_input_is_refused():
    with pytest.raises(ParameterError, match="no parameter 'nope'"):
        sweep(SC, random={"nope": "uniform(0,1)"}, overrides=FAST, progress=False)
    with pytest.raises(ParameterError, match="conflicts"):
        sweep(SC, random={"a": "uniform(0,1)"}, overrides={**FAST, "a": "0.5"}, progress=False)
    with pytest.raises(ParameterError, match="gamma"):
        sweep(SC, grid={"gamma": [-1]}, overrides=FAST, progress=False)
    with pytest.raises(ParameterError, match="same loop parameter"):
        sweep(SC, grid={"plant.a": [0.0]}, random={"a": "uniform(0,1)"}, overrides=FAST,
              progress=False)
    with pytest.raises(ParameterError, match="takes a name"):
        sweep(SC, random={"saturation": "uniform(0,1)"}, overrides=FAST, progress=False)


def test_dask_local_cluster_gives_the_same_table(omega_sweep, tmp_path):
    distributed = pytest.importorskip("distributed")
    with distributed.LocalCluster(n_workers=2, threads_per_worker=1, processes=True,
                                  host="127.0.0.1", dashboard_address=None) as cluster:
        res = sweep(SC, random=OMEGA, n=24, seed=7, overrides=FAST, progress=False,
                    dask=cluster.scheduler_address, out_dir=tmp_path / "d")
    assert res.backend == "dask"
    assert res.table.equals(omega_sweep.table)
    from adaptctl.studies.sweep import read_runs

    assert read_runs(tmp_path / "d").equals(omega_sweep.table)


def test_process_pool_gives_the_same_table(omega_sweep):
    res = sweep(SC, random=OMEGA, n=24, seed=7, overrides=FAST, progress=False,
                backend="processes", workers=2)
    assert res.table.equals(omega_sweep.table)


def test_trajectories_of_the_worst_and_of_listed_runs_are_kept(omega_sweep, tmp_path):
    res = sweep(SC, random=OMEGA, n=24, seed=7, overrides=FAST, progress=False,
                out_dir=tmp_path / "k", keep_runs=[3], keep_worst=2, by="theta_err.a")
    err = np.abs(omega_sweep.column("theta_err.a"))
    worst = set(np.argsort(-err)[:2].tolist())
    files = sorted(p.name for p in (tmp_path / "k" / "trajectories").iterdir())
    assert files == [f"run-{r:06d}.csv" for r in sorted(worst | {3})]
    # the kept trajectory is the run of the table: its final estimate is the row's
    r = sorted(worst)[0]
    data = np.loadtxt(tmp_path / "k" / "trajectories" / f"run-{r:06d}.csv", delimiter=",",
                      skiprows=1)
    header = (tmp_path / "k" / "trajectories" / f"run-{r:06d}.csv").read_text().split("\n")[0]
    col = header.split(",").index("theta_hat.a")
    assert data[-1, col] == pytest.approx(res.column("theta_hat.a")[r], rel=1e-9)
    assert data[-1, 0] == 10.0
    with pytest.raises(ParameterError, match="not a metric"):
        sweep(SC, random=OMEGA, n=2, overrides=FAST, progress=False, out_dir=tmp_path / "x",
              keep_worst=1, by="status")


def test_a_sliding_sweep_adds_the_chattering_of_each_run():
    # issue 12, item 3: the sliding paper's chattering measure as sweep columns, computed
    # from each run's recorded u; against the measure on the run done on its own
    from adaptctl.analysis.chattering import chattering

    name = "sliding-flexjoint-nominal"
    over = {"T": "2"}
    res = sweep(name, grid={"k_c": [5.0, 20.0]}, overrides=over, progress=False)
    t = res.table
    assert t.column("status").to_pylist() == ["ok", "ok"]
    for r, k_c in enumerate((5.0, 20.0)):
        one, _, _ = get(name).run({**over, "k_c": str(k_c)})
        want = chattering(one.t, one.signal("u"), grid=1e-3, t0=1.0)
        for k in ("sign_changes_per_s", "total_variation_per_s",
                  "high_frequency_power_share"):
            assert t.column(f"chattering.{k}")[r].as_py() == pytest.approx(want[k], rel=1e-12)
    # a larger switching gain chatters more (the paper's trade-off)
    tv = t.column("chattering.total_variation_per_s").to_pylist()
    assert tv[1] > tv[0]


def test_ctrl_c_inside_a_part_write_writes_the_batch_once(tmp_path, monkeypatch):
    """A Ctrl-C landing while a batch is being written and recorded (here: between the part's
    file and the buffer's clearing, where a clean-clone CI run once put it) is held back to
    the batch's end: the study stops as interrupted with every finished run written once.
    Before, the final flush wrote the same batch into a second part."""
    import os
    import signal

    import pyarrow as pa
    import pyarrow.parquet as pq

    from adaptctl.studies.sweep import SweepInterrupted

    real = pa.Table
    calls = [0]

    class Table:  # pa.Table with from_pylist counted: the 2nd call is flush()'s own
        @staticmethod
        def from_pylist(*a, **k):
            out = real.from_pylist(*a, **k)
            calls[0] += 1
            if calls[0] == 2:
                os.kill(os.getpid(), signal.SIGINT)
            return out

    monkeypatch.setattr(pa, "Table", Table)
    out = tmp_path / "s"
    # Python's own SIGINT handler, as in a foreground process: a job a shell started in the
    # background (a CI harness) inherits SIGINT ignored, and the Ctrl-C would never land
    old = signal.signal(signal.SIGINT, signal.default_int_handler)
    try:
        with pytest.raises(SweepInterrupted) as info:
            sweep(SC, random=["a=uniform(-1.9,1.9)"], n=40, overrides=FAST, out_dir=out,
                  batch_size=5, progress=False)
    finally:
        signal.signal(signal.SIGINT, old)
    monkeypatch.setattr(pa, "Table", real)  # before reading the parts back
    assert calls[0] >= 2
    runs = pq.read_table(out / "runs.parquet").column("run").to_pylist()
    assert len(runs) == len(set(runs)) and 0 < len(runs) < 40
    got = info.value.result.table.column("run").to_pylist()
    assert sorted(got) == sorted(runs)
