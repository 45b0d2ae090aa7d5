"""adaptctl and python-control together (Khalil, Lecture 4, Example 1 with c known, slides 31-32).

1. The closed loop exported as a ``control.NonlinearIOSystem`` and simulated by
   ``control.input_output_response``, beside adaptctl's own ``simulate``.
2. The controller alone (reference model, high-gain observer, certainty-equivalence control,
   projection law), input ``y`` and output ``u``, wired by ``control.interconnect`` to
   python-control's own model of the plant ``G(s) = c / (s (s + a))``, and to a plant with
   an extra actuator lag ``G(s) / (0.05 s + 1)`` that the design did not model.
3. ``control.linearize`` of the closed loop at its initial state: the fast observer poles
   (about ``-1/eps`` for eps = 0.01).
4. A transfer function as the reference model.

Run: ``python examples/python_control_interop.py`` (needs ``pip install adaptctl[control]``;
a few seconds once the loops are compiled).
"""

from __future__ import annotations

import numpy as np

import control
from adaptctl import scenarios
from adaptctl.components import SineCommand
from adaptctl.interop.control import (
    controller_iosys,
    controller_loop,
    reference_from_tf,
    to_iosys,
)
from adaptctl.sim import simulate

TIGHT = {"rtol": 1e-9, "atol": 1e-11}


def main() -> None:
    setup, _ = scenarios.get("khalil-ex1-known-c").build({})
    loop = setup.loop
    T = np.linspace(0.0, 10.0, 1001)

    # 1. the whole loop in python-control
    sys_cl = to_iosys(loop)
    res = control.input_output_response(sys_cl, T, 0, loop.initial_state(),
                                        solve_ivp_kwargs=TIGHT)
    own = simulate(loop, t_eval=T, rtol=1e-9, atol=1e-11)
    print(f"closed loop {sys_cl.state_labels}")
    print(f"  max |y_control - y_adaptctl| = {np.abs(res.outputs[0] - own.signal('y')).max():.2e}")

    # 2. the controller alone, interconnected with the user's plants by the names y and u
    ctrl = controller_iosys(loop)
    x0_ctrl = controller_loop(loop).initial_state()
    a, c = 1.0, 2.0
    G = control.tf([c], [1.0, a, 0.0])
    for label, plant_tf in (("G(s)", G), ("G(s)/(0.05s+1)", G * control.tf([1.0], [0.05, 1.0]))):
        plant = control.ss(plant_tf, inputs="u", outputs="y", name="plant")
        cl = control.interconnect([plant, ctrl], inputs=[], outputs=["y", "u"])
        x0 = np.concatenate([np.zeros(plant.nstates), x0_ctrl])
        r = control.input_output_response(cl, T, 0, x0, solve_ivp_kwargs=TIGHT)
        e = r.outputs[0] - own.signal("yr")
        print(f"  plant {label:16s} max |y - y_r| over the last 2 s: "
              f"{np.abs(e[T >= 8.0]).max():.3e}")

    # 3. linearisation at the initial state
    lin = control.linearize(sys_cl, loop.initial_state(), [])
    poles = np.sort_complex(np.linalg.eigvals(lin.A))
    print("  poles of the linearisation at x0:", np.array2string(poles, precision=2))

    # 4. a transfer function as the reference model: y_r = 1 / (s + 1)^2 r
    ref = reference_from_tf(control.tf([1.0], [1.0, 2.0, 1.0]), SineCommand(1.0, 1.0))
    print(f"  reference from tf: {type(ref).__name__}, den = {ref.den}, b0 = {ref.gain}")


if __name__ == "__main__":
    main()
