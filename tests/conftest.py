import matplotlib
from hypothesis import settings

matplotlib.use("Agg")  # figures in tests never need a screen

# No timing assertions in tests: in a fresh checkout the first example of a property test
# compiles its kernel, which takes longer than Hypothesis's 200 ms deadline on a loaded
# machine (.ci/run failed that way on test_projection_never_increases_V).
settings.register_profile("adaptctl", deadline=None)
settings.load_profile("adaptctl")
