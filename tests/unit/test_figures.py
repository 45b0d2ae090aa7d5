"""Every scenario's figure labels every panel's axes (time in seconds, the quantity and
its unit) and says in its title how the run was made: the feedback mode, sampling and
noise (the sampled-data figure once carried the continuous one's title)."""

import matplotlib
import pytest

from adaptctl.scenarios import get, names

matplotlib.use("Agg")

SHORT = {"T": "1", "dt_save": "0.01"}
SMALL = {"farrell-polycarpou": {"N": "40"}, "seshagiri-khalil": {"N": "40"}}


def _figure(name, over=(), feedback="output"):
    sc = get(name)
    setup, values = sc.build({**SHORT, **SMALL.get(name, {}), **dict(over)}, feedback)
    res = sc.simulate(setup)
    return sc.figure(res, setup, values)


@pytest.mark.parametrize("name", names())
def test_every_panel_is_labelled_and_the_title_says_the_mode(name):
    import matplotlib.pyplot as plt

    fig = _figure(name)
    try:
        for ax in fig.axes:
            # a twin (a right-hand y axis over the same time axis) has no x axis of its own
            assert (ax.get_xlabel() or not ax.xaxis.get_visible()) and ax.get_ylabel(), (
                name, ax.get_title())
        assert "output feedback" in fig._suptitle.get_text()
    finally:
        plt.close(fig)


def test_a_sampled_noisy_run_says_so_in_its_title():
    import matplotlib.pyplot as plt

    fig = _figure("khalil-ex1-unknown", {"Ts": "0.002", "noise_std": "0.001"})
    try:
        title = fig._suptitle.get_text()
        assert "sampled, Ts = 0.002 s" in title and "noise std 0.001 held at 1000 /s" in title
        assert all(ax.get_xlabel() == "t [s]" for ax in fig.axes)
    finally:
        plt.close(fig)


def test_the_sliding_study_draws_dots_on_its_log_axes_and_no_crowded_labels():
    """Bars on a log axis start at an arbitrary value (their length means nothing), and the
    minor ticks' labels of a narrow log span ran together."""
    import matplotlib.pyplot as plt
    from matplotlib.patches import Rectangle

    from adaptctl.studies.sliding import plot_sliding_study

    rows = [{"scenario": sc, "change": ch, "status": "ok", "sign_changes_per_s": v,
             "max_abs_e_5_10s": e}
            for sc in ("sliding-flexjoint-nominal", "sliding-flexjoint-uncertain")
            for ch, v, e in (("defaults", 580.0, 0.0046), ("k_o = 100", 420.0, 0.006),
                             ("lambda = 1", 16.0, 0.05))]
    fig = plot_sliding_study(rows)
    try:
        for ax in fig.axes:
            assert ax.get_xscale() == "log"
            assert not [p for p in ax.patches if isinstance(p, Rectangle)]  # no bars
            assert not [t.get_text() for t in ax.get_xticklabels(minor=True) if t.get_text()]
            assert ax.get_xlabel()
    finally:
        plt.close(fig)
