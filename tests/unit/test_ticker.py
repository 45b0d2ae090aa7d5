"""Progress through a compile: a step that takes long says what it compiles and how long
it has taken, every `every` seconds; a quick one (a cache load) says nothing."""

import time

from adaptctl.sim.ticker import reporting_to, ticking


def test_a_long_step_reports_while_it_runs_and_a_quick_one_is_silent():
    lines = []
    with reporting_to(lambda line, final: lines.append((line, final))):
        with ticking("a quick step", delay=0.5, every=0.1):
            time.sleep(0.05)
        assert lines == []
        with ticking("the driver", delay=0.1, every=0.1):
            time.sleep(0.45)
    assert lines[0] == ("compiling the driver ...", False)
    assert len(lines) >= 4  # the first line, updates every 0.1 s, the last
    assert all(not final for _, final in lines[:-1]) and lines[-1][1]
    assert lines[-1][0].startswith("compiled the driver in 0.")


def test_without_a_callback_nothing_is_reported_and_errors_pass():
    try:
        with ticking("x", delay=0.0, every=0.01):
            raise ValueError("through")
    except ValueError as exc:
        assert str(exc) == "through"
