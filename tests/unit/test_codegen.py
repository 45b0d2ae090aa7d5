"""C code generation: the printed controller compiles warning-free and, in the loop, gives
the simulator's u.

Independent facts checked here: the generated C, compiled by the system's compiler with
``-Werror`` (and, once, with AddressSanitizer and UBSan), computes at every sample the u of
adaptctl's own ``discrete_law=1`` run, in the closed loop (the plant integrated by adaptctl,
the controller the compiled code) and fed the simulator's measurements through ``main.c``;
the files keep the API the issue fixes; a kernel outside the translatable subset is refused
with its name and line; the header names every design constant as ``adaptctl params``
does.
"""

from __future__ import annotations

import re
import shutil
import subprocess

import numpy as np
import pytest
from numba import njit

from adaptctl import codegen
from adaptctl.codegen import kernel_c
from adaptctl.codegen.pil import CFLAGS, compile_files
from adaptctl.errors import AdaptctlError, ParameterError
from adaptctl.sim import simulate

pytestmark = pytest.mark.skipif(shutil.which("cc") is None, reason="no C compiler (cc)")

#: every Khalil scenario and a scenario file: (scenario, horizon of the fast check)
SCOPE = [("khalil-ex1-unknown", 5.0), ("khalil-ex1-known-c", 5.0), ("khalil-ex2", 5.0),
         ("khalil-flexjoint", 5.0), ("examples/pendulum.toml", 5.0)]


@pytest.fixture(scope="module", params=[s for s, _ in SCOPE])
def generated(request, tmp_path_factory):
    from tests.cli.test_documented_commands import ROOT

    name = request.param
    target = str(ROOT / name) if name.endswith(".toml") else name
    out = tmp_path_factory.mktemp(name.replace("/", "_").replace(".", "_"))
    return name, codegen.generate(target, out, {"Ts": "1e-3"}), out


def test_the_folder_builds_warning_free_with_the_makefile(generated):
    _, gen, out = generated
    assert sorted(p.name for p in out.iterdir()) == sorted(
        ["ctrl.h", "ctrl.c", "main.c", "Makefile", "README.md", "codegen.json"])
    r = subprocess.run(["make", "CFLAGS=" + " ".join(CFLAGS)], cwd=out, capture_output=True,
                       text=True)
    assert r.returncode == 0, r.stderr
    assert "warning" not in r.stderr
    assert (out / "libctrl.a").exists() and (out / "ctrl_example").exists()


def test_the_api_and_the_dependencies_are_the_contract(generated):
    _, gen, out = generated
    h, c = (out / "ctrl.h").read_text(), (out / "ctrl.c").read_text()
    assert "void ctrl_init(ctrl_state *s, const ctrl_params *p);" in h
    assert "double ctrl_step(ctrl_state *s, const ctrl_params *p, double t, double y);" in h
    assert "extern const ctrl_params ctrl_default_params;" in h
    assert re.findall(r"#include\s*(\S+)", c) == ["<math.h>", '"ctrl.h"']
    assert not re.findall(r"#include", h)
    code = re.sub(r"/\*.*?\*/", "", h + c, flags=re.S)  # the code, without comments
    for bad in (r"\bmalloc\b", r"\bcalloc\b", r"\bfree\s*\(", r"\bstatic\b", r"\balloca\b"):
        assert not re.search(bad, code), bad
    # the only object at file scope is the constant parameter set: no global mutable state
    assert re.findall(r"^(?:const )?\w+ \w+ = ", code, flags=re.M) == [
        "const ctrl_params ctrl_default_params = "]
    # no recursion: the step and init call no function of the file
    body = c.split("double ctrl_step", 1)[1]
    assert "ctrl_step(" not in body and "ctrl_init(" not in body
    # the estimates are documented struct fields
    assert "theta_hat[" in h and "e_hat[" in h


def test_parameter_members_are_the_loop_names(generated):
    _, gen, out = generated
    plan = gen.setup.loop.engine.plan
    h = (out / "ctrl.h").read_text()
    members = re.findall(r"ctrl_real (\w+);  /\* (\S+) \*/", h.split("ctrl_state;", 1)[1])
    for member, public in members:
        assert member == public.replace(".", "_")
        assert public in plan.param_names
    assert "sampler.Ts" in dict((b, a) for a, b in members)


def test_the_compiled_controller_in_the_loop_gives_the_simulators_u(generated):
    name, gen, _ = generated
    T = dict(SCOPE)[name]
    v = codegen.verify(gen, t_final=T)
    assert v.status == "ok" and v.init_matches
    assert v.samples == int(round(T / 1e-3)) + 1
    assert v.max_abs_du <= codegen.TOLERANCE, v
    assert v.max_abs_u > 0.1  # the loop did something


def _replay_input(gen, T):
    setup = gen.setup
    part = gen.source.partition
    eng = setup.loop.engine
    pv = setup.params if setup.params is not None else eng.param_vector()
    Ts = float(pv[eng.plan.ts_index])  # every sample, as the board sees them
    res = simulate(eng, T, options=setup.options, dt_save=Ts, params=setup.params,
                   record=("u", part.measurement))
    ys = res.signal(part.measurement)
    lines = "".join(f"{float(t)!r} {float(y)!r}\n" for t, y in zip(res.t, ys))
    return lines, res.signal("u")


def _read_u(text):
    return np.array([float(line.split()[1]) for line in text.splitlines()])


def test_main_c_under_address_and_undefined_behaviour_sanitizers(tmp_path):
    gen = codegen.generate("khalil-ex1-unknown", tmp_path / "g", {"Ts": "1e-3"})
    exe = compile_files([tmp_path / "g" / "main.c", tmp_path / "g" / "ctrl.c"],
                        tmp_path / "ex_san", extra=("-fsanitize=address,undefined",
                                                    "-fno-sanitize-recover=all",
                                                    "-fno-omit-frame-pointer", "-g"))
    inp, u_sim = _replay_input(gen, 3.0)
    r = subprocess.run([str(exe)], input=inp, capture_output=True, text=True)
    assert r.returncode == 0, r.stderr[-2000:]
    assert "runtime error" not in r.stderr
    u_c = _read_u(r.stdout)
    assert u_c.size == u_sim.size
    assert np.abs(u_c - u_sim).max() <= codegen.TOLERANCE


def test_float_build_reports_its_relative_difference(tmp_path):
    gen = codegen.generate("khalil-ex1-unknown", tmp_path, {"Ts": "1e-3"}, real="float")
    assert "typedef float ctrl_real;" in gen.source.header
    assert "sinf(" in gen.source.source and " sin(" not in gen.source.source
    v = codegen.verify(gen, t_final=5.0)
    assert v.status == "ok"
    assert 0 < v.rel_du < 1e-3, v  # float, not double: a difference, and a small one


def test_a_kernel_outside_the_subset_is_refused_with_its_line():
    @njit
    def loops_until(x, p):
        while x[0] < p[0]:
            x[0] += 1.0

    em = kernel_c.Emitter()
    with pytest.raises(kernel_c.KernelTranslationError, match=r"loops_until \(line \d+\): a "
                       r"While statement"):
        kernel_c.translate_call(em, loops_until, [kernel_c.Arr(("a",)), kernel_c.Arr(("b",))],
                                "component 'observer'")

    @njit
    def int_of_float(x, p):
        for i in range(int(p[0])):
            x[i] = 0.0

    with pytest.raises(kernel_c.KernelTranslationError, match="range.* not known integers"):
        kernel_c.translate_call(em, int_of_float, [kernel_c.Arr(("a",)), kernel_c.Arr(("b",))],
                                "component 'observer'")


def test_translation_unrolls_integer_loops_and_keeps_float_branches():
    from adaptctl.components.controller import _clip
    from adaptctl.components.sampled import _chain_step

    em = kernel_c.Emitter()
    kernel_c.translate_call(em, _chain_step, [kernel_c.Arr(("z0", "z1")), kernel_c.Real("v"),
                                              2.0, kernel_c.Real("Ts")], "c")
    text = "\n".join(em.lines)
    assert "for" not in text and "z0 = " in text and "z1 = " in text
    em = kernel_c.Emitter("float")
    kernel_c.translate_call(em, _clip, [kernel_c.Real("x"), kernel_c.Real("L")], "c", ret="o")
    text = "\n".join(em.lines)
    assert re.search(r"if \(\(x > L\)\)", text) and "break;" in text and "o = " in text
    assert "(-L)" in text


def test_loops_without_a_c_form_are_refused_naming_the_component(tmp_path):
    from tests.unit.own_components import EXTENDED  # an observer with no discrete form

    from adaptctl.codegen import kernel_c as kc

    @njit
    def jumps(x, p):  # a run-time index into entries that are not one C array
        x[int(p[0])] = 1.0

    with pytest.raises(kc.KernelTranslationError, match="not one C array"):
        kc.translate_call(kc.Emitter(), jumps, [kc.Arr(("s->a", "s->b")), kc.Arr(("q",))],
                          "component 'observer'")
    with pytest.raises(ParameterError, match="--set Ts="):
        codegen.generate("khalil-ex1-unknown", None, {})
    with pytest.raises(ParameterError, match="discrete_law must be 1"):
        codegen.generate("khalil-ex1-unknown", None, {"Ts": "1e-3", "discrete_law": "0"})
    with pytest.raises(ParameterError, match="not a C identifier"):
        codegen.generate("khalil-ex1-unknown", None, {"Ts": "1e-3"}, name="int")
    with pytest.raises(AdaptctlError, match="observer.*discrete-time form"):
        codegen.generate("khalil-ex1-unknown", None, {"Ts": "1e-3"},
                         components={"observer": EXTENDED})


def test_the_example_runs_from_design_to_host_binary(tmp_path):
    import os
    import sys
    from pathlib import Path

    script = Path(__file__).resolve().parents[2] / "examples" / "codegen_pil.py"
    r = subprocess.run([sys.executable, str(script)], cwd=tmp_path, capture_output=True,
                       text=True, timeout=600, env={**os.environ, "MPLBACKEND": "Agg"})
    assert r.returncode == 0, r.stderr
    assert "double: 20001 samples, max |u_C - u_sim| = 0 " in r.stdout
    assert "host example: 20001 samples, max |u - u_sim| = 0" in r.stdout
    assert (tmp_path / "results" / "codegen_pil.png").exists()
    assert (tmp_path / "results" / "codegen" / "float" / "ctrl.c").exists()


def test_cli_codegen_verify_and_its_exit_statuses(tmp_path, capsys):
    from adaptctl.cli import main

    out = tmp_path / "ex2"
    assert main(["codegen", "khalil-ex2", "--set", "Ts=1e-3", "--set", "T=3", "--out",
                 str(out), "--verify", "--quiet"]) == 0
    text = capsys.readouterr().out
    assert "max |u_C - u_sim| = 0 " in text and "ok: within 1e-09" in text
    readme = (out / "README.md").read_text()
    assert "Last verification (double, 3001 samples over 3 s)" in readme
    assert '"max_abs_du": 0.0' in (out / "codegen.json").read_text()
    assert main(["codegen", "khalil-ex2", "--out", str(tmp_path / "x")]) == 2
    assert "--set Ts=" in capsys.readouterr().err
    assert main(["codegen", "khalil-ex2", "--set", "Ts=1e-3", "--set", "observer=low-power",
                 "--out", str(tmp_path / "x")]) == 2
    assert "has no discrete-time form" in capsys.readouterr().err
    assert main(["codegen", "khalil-ex2", "--set", "Ts=1e-3", "--name", "a-b", "--out",
                 str(tmp_path / "x")]) == 2
    # a float build whose 24 bits cannot carry the design: exit 1, saying why
    assert main(["codegen", "khalil-flexjoint", "--set", "Ts=1e-3", "--set", "T=2",
                 "--real", "float", "--out", str(tmp_path / "fj"), "--verify",
                 "--quiet"]) == 1
    assert "float's 24 bits do not carry this design" in capsys.readouterr().err


@pytest.mark.parametrize("name", [s for s, _ in SCOPE])
def test_over_the_whole_horizon_the_double_build_is_the_simulator(name, tmp_path):
    from tests.cli.test_documented_commands import ROOT

    target = str(ROOT / name) if name.endswith(".toml") else name
    gen = codegen.generate(target, None, {"Ts": "1e-3"})
    v = codegen.verify(gen, workdir=tmp_path)
    assert v.status == "ok" and v.t_final == gen.setup.t_final
    assert v.max_abs_du <= codegen.TOLERANCE, v


@pytest.mark.parametrize("scenario, extra", [
    ("sliding-flexjoint-nominal", {"Ts": "1e-3", "T": "3"}),
    ("sliding-flexjoint-uncertain", {"Ts": "1e-3", "T": "3"}),
    # N = 20 weights: every loop over them is unrolled, and the C compiler's time grows with
    # the file (N = 100: 250 KB of C, about 6 s to compile)
    ("seshagiri-khalil", {"Ts": "1e-4", "T": "1", "approximator": "poly", "N": "20"}),
    ("seshagiri-khalil", {"Ts": "1e-4", "T": "1", "N": "20"}),  # the spline: run-time index
    ("farrell-polycarpou", {"Ts": "1e-4", "T": "1", "approximator": "fuzzy", "N": "20"}),
])
def test_sliding_and_approximation_controllers_in_the_loop(scenario, extra, tmp_path):
    # the Euler-discrete controller side (adaptctl.sim.euler) printed as C: the sliding
    # observer-controller (a structural relative degree from the parameters) and the
    # approximation-based controllers, their weights as state
    gen = codegen.generate(scenario, tmp_path, extra)
    v = codegen.verify(gen)
    assert v.status == "ok" and v.max_abs_du <= codegen.TOLERANCE, v
    h = (tmp_path / "ctrl.h").read_text()
    if scenario.startswith("sliding"):
        assert "controller_rho;  /* controller.rho */  /* structural" in h
        r = subprocess.run(["make", "CFLAGS=" + " ".join(CFLAGS)], cwd=tmp_path,
                           capture_output=True, text=True)
        assert r.returncode == 0, r.stderr


def test_the_spline_controller_under_sanitizers(tmp_path):
    # run-time indices into the weights' C array: AddressSanitizer and UBSan watch them
    gen = codegen.generate("farrell-polycarpou", tmp_path / "g", {"Ts": "1e-4", "T": "1",
                                                                  "N": "20"})
    assert "rate[" in (tmp_path / "g" / "ctrl.h").read_text()  # the Euler rates, apart
    exe = compile_files([tmp_path / "g" / "main.c", tmp_path / "g" / "ctrl.c"],
                        tmp_path / "ex_san", extra=("-fsanitize=address,undefined",
                                                    "-fno-sanitize-recover=all", "-g"))
    inp, u_sim = _replay_input(gen, 1.0)
    r = subprocess.run([str(exe)], input=inp, capture_output=True, text=True)
    assert r.returncode == 0 and "runtime error" not in r.stderr, r.stderr[-2000:]
    assert np.abs(_read_u(r.stdout) - u_sim).max() <= codegen.TOLERANCE


def _c_matches_numba(kernel, args_spec, n_in, n_out, tmp_path, ret=None):
    """Translate ``kernel`` with ``in[..]`` / ``out[..]`` places, compile it in a C main
    that reads the inputs from argv, and compare in and out with numba's on a few points."""
    em = kernel_c.Emitter()
    kernel_c.translate_call(em, kernel, args_spec, "test", ret=ret)
    src = ("#include <math.h>\n#include <stdio.h>\n#include <stdlib.h>\n"
           "int main(int argc, char **argv) { double in[4], out[4]; int i; (void)argc;\n"
           "for (i = 0; i < 4; i++) { in[i] = atof(argv[1 + i]); out[i] = 0.25; }\n"
           + "\n".join(em.lines)
           + '\nfor (i = 0; i < 4; i++) printf("%.17g %.17g ", in[i], out[i]);\n'
           'return 0; }\n')
    (tmp_path / "k.c").write_text(src)
    exe = compile_files([tmp_path / "k.c"], tmp_path / "k")
    for vals in ((0.7, -0.3, 2.0, 0.0), (-2.5, 0.4, -0.1, 1.0), (1.5, 2.0, -3.0, 0.5)):
        got = np.array(subprocess.run([str(exe), *map(repr, vals)], capture_output=True,
                                      text=True, check=True).stdout.split(), float)
        i2, o2 = np.array(vals), np.full(4, 0.25)
        if ret is not None:
            o2[0] = kernel(*[i2[k] for k in range(len(args_spec))])
        else:
            kernel(*([i2[:n_in], o2[:n_out]] if n_out else [i2[:n_in]]))
        np.testing.assert_array_equal(got, np.column_stack([i2, o2]).ravel())


@njit
def _clamp_param(u, umax):
    if u > umax:
        u = umax
    return u


@njit
def _swap(x, out):
    a = x[0]
    b = x[1]
    a, b = b, a + b
    out[0] = a
    out[1] = b


@njit
def _swap_entries(x):
    x[0], x[1] = x[1], x[0]


@njit
def _writer(v, x):
    x[0] = 100.0
    return v + x[0]


@njit
def _caller(x, out):
    out[0] = _writer(x[0] * 2.0, x)


def test_translation_keeps_python_semantics_in_the_corner_cases(tmp_path):
    # found by review: a parameter reassigned in one branch, tuple assignment, an argument
    # expression over a place the callee writes
    R, A = kernel_c.Real, kernel_c.Arr
    _c_matches_numba(_clamp_param, [R("in[0]"), R("in[1]")], 2, 0, tmp_path, ret="out[0]")
    _c_matches_numba(_swap, [A(("in[0]", "in[1]")), A(("out[0]", "out[1]"))], 2, 2, tmp_path)
    _c_matches_numba(_swap_entries, [A(("in[0]", "in[1]"))], 2, 0, tmp_path)
    _c_matches_numba(_caller, [A(("in[0]", "in[1]")), A(("out[0]",))], 2, 1, tmp_path)


def test_prefix_cannot_take_the_shims_names():
    with pytest.raises(ParameterError, match="verification shim's own"):
        codegen.check_prefix("adaptctl_pil")
    with pytest.raises(ParameterError):
        codegen.generate("khalil-ex1-unknown", None, {"Ts": "1e-3", "discrete_law": "abc"})
