"""The sweep's explicit cases (a list of points, not a grid) and its configurable error
window: what the sampling and sliding studies run on."""

import json

import numpy as np
import pyarrow.parquet as pq
import pytest

from adaptctl.errors import ParameterError
from adaptctl.scenarios import get
from adaptctl.sim import simulate
from adaptctl.studies.sweep import SweepDefinition, sweep
from adaptctl.studies.sweep_store import red_column

SET = {"T": "3", "dt_save": "0.01"}


def test_cases_run_in_order_with_unset_parameters_at_their_resolved_values(tmp_path):
    out = tmp_path / "s"
    cases = [{}, {"gamma": 20}, {"a": 0.5, "saturation": "computed"}]
    res = sweep("khalil-ex1-unknown", cases=cases, overrides=SET, out_dir=out, progress=False)
    t = res.table
    assert t.column("run").to_pylist() == [0, 1, 2]
    assert t.column("gamma").to_pylist() == [10.0, 20.0, 10.0]  # 10: the scenario's value
    assert t.column("a").to_pylist() == [-1.0, -1.0, 0.5]
    assert t.column("saturation").to_pylist() == ["printed", "printed", "computed"]
    spec = json.loads((out / "study.json").read_text())
    assert spec["grids"] == [] and spec["cases"][2] == {"gamma": 10.0, "a": 0.5,
                                                         "saturation": "computed"}
    # each row is the run of its case done on its own
    sc = get("khalil-ex1-unknown")
    for r, case in enumerate(cases):
        one, _, _ = sc.run({**SET, **{k: str(v) for k, v in case.items()}})
        e = np.abs(one.signal("y") - one.signal("yr"))[one.t >= 3 - 10]
        assert t.column("max_error_last_10s")[r].as_py() == pytest.approx(e.max(), rel=1e-12)
    # a second call resumes with nothing to run; another list is another study
    again = sweep("khalil-ex1-unknown", cases=cases, overrides=SET, out_dir=out,
                  resume=True, progress=False)
    assert again.new_runs == 0 and again.table.equals(t)
    with pytest.raises(ParameterError, match="another definition"):
        sweep("khalil-ex1-unknown", cases=cases[:2], overrides=SET, out_dir=out,
              resume=True, progress=False)


def test_cases_are_checked():
    for kw, needle in [({"cases": [{}, {}]}, "same point"),
                       ({"cases": [{"gamma": -1}]}, "case 0"),
                       ({"cases": [{"nope": 1}]}, "no parameter 'nope'"),
                       ({"cases": []}, "no cases"),
                       ({"cases": {"gamma": 1}}, "list of mappings"),
                       ({"cases": [{}], "grid": {"gamma": [5]}}, "not both")]:
        with pytest.raises(ParameterError, match=needle):
            sweep("khalil-ex1-unknown", overrides=SET, progress=False, **kw)


def test_a_window_names_its_columns_and_is_the_reductions_window(tmp_path):
    sc = get("khalil-ex1-unknown")
    res = sweep(sc, grid={"eps": [0.01]}, overrides=SET, window=1.5, progress=False,
                out_dir=tmp_path / "s")
    names = res.table.schema.names
    assert "rms_error_last_1.5s" in names and "rms_error_last_10s" not in names
    assert json.loads((tmp_path / "s" / "study.json").read_text())["metrics_window_s"] == 1.5
    setup, _ = sc.build(sc.resolve({**SET, "eps": "0.01"}))
    one = simulate(setup.loop, setup.t_final, options=setup.options, dt_save=setup.dt_save,
                   params=setup.params, record="none",
                   reductions=setup.loop.summary_reductions(3.0, 1.5))
    assert res.table.column("rms_error_last_1.5s")[0].as_py() == one.reductions["rms_e"]
    assert res.table.column("max_error_last_1.5s")[0].as_py() == one.reductions["max_abs_e"]
    with pytest.raises(ParameterError, match="error window"):
        sweep(sc, grid={"eps": [0.01]}, overrides=SET, window=4, progress=False)


def test_the_default_definition_and_column_names_are_unchanged():
    assert red_column("rms_e") == "rms_error_last_10s"
    assert red_column("max_abs_e", 10) == "max_error_last_10s"
    assert red_column("peak_error", 2) == "peak_error"
    d = SweepDefinition("s", "output", 0, 1, (("gamma", (5.0,)),), ())
    spec = d.to_json()
    assert spec["metrics_window_s"] == 10.0 and "cases" not in spec
    assert d.point(0) == {"gamma": 5.0} and d.names == ("gamma",)


def test_a_case_study_is_simulated_again_from_its_definition(tmp_path):
    from adaptctl.studies.sweep import rerun

    out = tmp_path / "s"
    res = sweep("khalil-ex1-unknown", cases=[{}, {"gamma": 20}], overrides=SET, window=2,
                out_dir=out, progress=False)
    again = rerun(out, [1])[1]
    e = np.abs(again.signal("y") - again.signal("yr"))[again.t >= 1.0]
    assert res.table.column("max_error_last_2s")[1].as_py() == pytest.approx(e.max(),
                                                                               rel=1e-12)
