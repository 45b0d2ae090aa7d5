"""The generated controller on real targets: an ARM Cortex-M4 build (Debian's
``gcc-arm-none-eabi``) and a 32-bit ARM Linux build run under ``qemu-arm``.

Independent facts: the cross-compiler accepts the code warning-free with the Cortex-M4's
hard-float flags, and its ``.text`` (code and constants, as ``arm-none-eabi-size`` counts
them) stays within 4 KiB for Example 1's float build; the double build compiled for ARM
and run under qemu, fed the simulator's measurements, returns the simulator's u at every
sample. A missing tool skips its test and says which package provides it (``.ci/run``
installs them).
"""

from __future__ import annotations

import shutil
import subprocess

import numpy as np
import pytest

from adaptctl import codegen
from adaptctl.codegen.pil import CFLAGS
from tests.unit.test_codegen import _read_u, _replay_input

M4 = ("-mcpu=cortex-m4", "-mthumb", "-mfloat-abi=hard", "-mfpu=fpv4-sp-d16", "-Os")


def _need(tool: str, package: str):
    if shutil.which(tool) is None:
        pytest.skip(f"{tool} is missing (Debian package {package}; .ci/run installs it)")


def m4_sizes(folder, prefix="ctrl") -> dict:
    """``arm-none-eabi-size`` of the Cortex-M4 object: text, data, bss (bytes)."""
    obj = folder / f"{prefix}_m4.o"
    r = subprocess.run(["arm-none-eabi-gcc", *CFLAGS, *M4, "-c", "-o", str(obj),
                        str(folder / f"{prefix}.c")], capture_output=True, text=True)
    assert r.returncode == 0, r.stderr
    out = subprocess.run(["arm-none-eabi-size", str(obj)], capture_output=True, text=True,
                         check=True).stdout.splitlines()[1].split()
    return {"text": int(out[0]), "data": int(out[1]), "bss": int(out[2])}


@pytest.mark.parametrize("scenario", ["khalil-ex1-unknown", "khalil-ex2", "khalil-flexjoint"])
def test_float_build_cross_compiles_for_a_cortex_m4(scenario, tmp_path):
    _need("arm-none-eabi-gcc", "gcc-arm-none-eabi")
    codegen.generate(scenario, tmp_path, {"Ts": "1e-3"}, real="float")
    size = m4_sizes(tmp_path)
    assert size["data"] == 0 and size["bss"] == 0  # no mutable global state
    if scenario == "khalil-ex1-unknown":
        assert size["text"] <= 4096, size


def test_double_build_under_qemu_arm_gives_the_simulators_u(tmp_path):
    _need("arm-linux-gnueabihf-gcc", "gcc-arm-linux-gnueabihf")
    _need("qemu-arm", "qemu-user")
    gen = codegen.generate("khalil-ex1-unknown", tmp_path, {"Ts": "1e-3"})
    exe = tmp_path / "ex_arm"
    r = subprocess.run(["arm-linux-gnueabihf-gcc", *CFLAGS, "-static", "-o", str(exe),
                        str(tmp_path / "main.c"), str(tmp_path / "ctrl.c"), "-lm"],
                       capture_output=True, text=True)
    assert r.returncode == 0, r.stderr
    inp, u_sim = _replay_input(gen, 3.0)
    run = subprocess.run(["qemu-arm", str(exe)], input=inp, capture_output=True, text=True,
                         timeout=120)
    assert run.returncode == 0, run.stderr
    u_arm = _read_u(run.stdout)
    assert u_arm.size == u_sim.size
    assert np.abs(u_arm - u_sim).max() <= codegen.TOLERANCE
