"""Parameter studies over a scenario: runs, one compile, resumable tables and figures."""

from adaptctl.studies.epsilon import STUDY_COLUMNS, EpsilonStudy, epsilon_study, plot_epsilon_study

__all__ = ["STUDY_COLUMNS", "EpsilonStudy", "epsilon_study", "plot_epsilon_study"]
