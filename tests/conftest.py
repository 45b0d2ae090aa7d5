import os

# One BLAS thread per process: the suite runs on 2 pytest-xdist workers on 2 cores, and
# OpenBLAS's default of one thread per core made the approximation designs' least-squares
# fits 10-20 times slower under that load (measured: 22.5 s instead of 1.4 s). Set before
# numpy is imported (matplotlib imports it); subprocesses of the CLI tests inherit it.
os.environ.setdefault("OPENBLAS_NUM_THREADS", "1")

import matplotlib
from hypothesis import settings

matplotlib.use("Agg")  # figures in tests never need a screen

# No timing assertions in tests: in a fresh checkout the first example of a property test
# compiles its kernel, which takes longer than Hypothesis's 200 ms deadline on a loaded
# machine (.ci/run failed that way on test_projection_never_increases_V).
settings.register_profile("adaptctl", deadline=None)
settings.load_profile("adaptctl")

import pytest  # noqa: E402


@pytest.fixture(scope="session")
def scenario_setup():
    """``scenario_setup(name, feedback="output")``: the built-in scenario's set-up at its
    defaults, built and compiled once a session (on each pytest-xdist worker), shared by
    the tests that need a loop but not a build of their own. (Loops of one structure share
    one compiled glue in any case, in the process and on disk.)"""
    from adaptctl.scenarios import get

    built = {}

    def setup(name: str, feedback: str = "output"):
        if (name, feedback) not in built:
            s, _ = get(name).build({}, feedback)
            s.loop.engine.compile()
            built[name, feedback] = s
        return built[name, feedback]

    return setup


# The slow tier: tests that take more than about a second each on 2 cores (a subprocess, a
# new loop's compile, a long or many runs, a sweep, a Dask cluster, a browser), measured
# with `pytest --durations=0`. `python3 -m pytest -m "not slow"` runs the rest, the fast
# tier, in under a minute; the full suite runs all. A new test that is slow goes here (or
# gets @pytest.mark.slow); tests/unit/test_test_tiers.py checks every name exists.
SLOW_TESTS = {
    "tests/unit/test_own_plant.py": (
        "test_file_expressions_and_functions_match_the_builtin_pendulum",
        "test_a_van_der_pol_file_meets_its_designed_bound",
        "test_noise_in_state_feedback_is_refused_with_the_reason",
        "test_a_gain_that_vanishes_on_X_is_refused",
        "test_the_design_command_reports_an_approximation_file",
    ),
    "tests/unit/test_param_ranges.py": (
        "test_params_lists_exactly_what_set_accepts",
        "test_every_scenarios_defaults_lie_in_their_declared_ranges",
        "test_sweep_refuses_a_dotted_value_out_of_range",
        "test_initial_error_outside_e0_warns_with_the_numbers",
    ),
    "tests/cli/test_documented_commands.py": (
        "test_every_documented_command_runs",
    ),
    "tests/unit/test_observer_family.py": (
        "test_each_observer_recovers_state_feedback",
        "test_every_observer_runs_on_every_khalil_scenario",
    ),
    "tests/unit/test_codegen.py": (
        "test_over_the_whole_horizon_the_double_build_is_the_simulator",
        "test_the_example_runs_from_design_to_host_binary",
    ),
    "tests/cli/test_cli.py": (
        "test_run_writes_contract_files",
    ),
    "tests/cli/test_cli_approximation.py": (
        "test_run_writes_approx_error_weight_norm_and_the_designed_bound",
    ),
    "tests/cli/test_cli_design_study.py": (
        "test_design_prints_and_writes_the_report",
        "test_python_example_runs",
        "test_scenario_file_runs_and_designs",
        "test_study_writes_rows_and_resumes",
    ),
    "tests/cli/test_cli_report.py": (
        "test_the_report_of_a_run_shows_the_scenarios_figure_and_design",
        "test_the_report_of_a_sweep_shows_definition_metrics_worst_runs_and_failures",
        "test_two_swept_parameters_are_drawn_as_a_plane",
    ),
    "tests/cli/test_cli_sampling.py": (
        "test_sampled_data_example_runs",
        "test_sampling_study_writes_rows_and_a_figure",
    ),
    "tests/cli/test_cli_sliding_study.py": (
        "test_sliding_study_writes_rows_and_the_relay_chatters_more",
    ),
    "tests/cli/test_cli_sweep.py": (
        "test_ctrl_c_then_sigkill_then_resume_loses_and_duplicates_nothing",
        "test_the_monte_carlo_example_runs",
    ),
    "tests/cli/test_compile_progress.py": (
        "test_a_long_compile_in_a_run_reports_its_elapsed_time_every_2_s",
        "test_quiet_run_says_nothing_about_a_long_compile",
        "test_a_new_loop_in_a_fresh_cache_reports_its_compile_as_separate_lines",
    ),
    "tests/cli/test_lock_file.py": (
        "test_no_lock_file_remains_after_a_command",
    ),
    "tests/cli/test_warm.py": (
        "test_warm_compiles_once_then_finds_it_cached_and_a_run_only_loads",
    ),
    "tests/cli/test_first_minutes.py": (
        "test_design_report_shows_the_zero_dynamics_method_not_a_placeholder",
        "test_run_header_states_the_feedback_mode",
    ),
    "tests/cli/test_study_hardening.py": (
        "test_on_a_dask_cluster_the_rows_are_the_same",
        "test_the_report_of_a_study_simulates_its_worst_runs_again",
    ),
    "tests/integration/test_default_accuracy.py": (
        "test_default_run_matches_a_converged_reference",
    ),
    "tests/property/test_projection.py": (
        "test_estimates_stay_in_omega_delta",
    ),
    "tests/reproduction/test_approximation_control.py": (
        "test_weights_stay_in_their_projection_set",
        "test_farrell_polycarpou_keeps_g0_plus_g_hat_away_from_zero",
        "test_output_feedback_recovers_state_feedback_as_eps_decreases",
        "test_ultimate_bound_is_met_with_the_designed_mu_and_gamma",
    ),
    "tests/reproduction/test_flexjoint.py": (
        "test_single_sinusoid_reference_is_reported_not_exciting",
    ),
    "tests/reproduction/test_khalil_ex1.py": (
        "test_dopri5_matches_independent_python_solution",
    ),
    "tests/reproduction/test_sliding_flexjoint.py": (
        "test_cli_run_writes_the_contract_columns_and_the_figure",
    ),
    "tests/security/test_fuzz.py": (
        "test_bad_argument_lists_exit_2_without_a_traceback",
        "test_mutated_scenario_files_never_escape_or_execute",
    ),
    "tests/unit/test_analysis.py": (
        "test_ex2_zero_dynamics_bound_and_saturation_levels",
        "test_ex1_saturation_maxima_and_the_printed_levels",
        "test_ex2_design_constants",
        "test_ex2_regressor_along_the_reference_is_the_closed_form",
        "test_unstable_zero_dynamics_are_reported",
        "test_zero_dynamics_bound_against_a_linear_case",
    ),
    "tests/unit/test_approx_components.py": (
        "test_projected_weights_never_leave_omega_delta",
    ),
    "tests/unit/test_approx_dynamic_extension.py": (
        "test_designed_bound_is_met",
    ),
    "tests/unit/test_approximators.py": (
        "test_kernel_allocates_nothing_and_writes_exactly_N",
    ),
    "tests/unit/test_cache.py": (
        "test_damaged_generated_module_entry_is_rebuilt",
        "test_damaged_package_kernel_entries_are_rebuilt",
        "test_loading_cached_code_skips_numbas_registries_and_a_compile_still_works",
        "test_read_only_install_and_home_run",
    ),
    "tests/unit/test_cache_concurrency.py": (
        "test_two_processes_compiling_one_loop_into_a_fresh_cache_agree_with_a_serial_run",
    ),
    "tests/unit/test_closed_loop.py": (
        "test_second_process_loads_kernels_from_disk_cache",
    ),
    "tests/unit/test_design_cache.py": (
        "test_scenario_file_levels_from_cache_equal_a_fresh_design",
    ),
    "tests/unit/test_dynamic_extension.py": (
        "test_two_input_integrators",
    ),
    "tests/unit/test_interop_control.py": (
        "test_controller_alone_with_python_control_plant",
        "test_tf_plant_step_response_matches_control",
        "test_tf_reference_model_matches_lsim",
    ),
    "tests/unit/test_method_registry.py": (
        "test_fixed_step_order",
    ),
    "tests/unit/test_named_recording.py": (
        "test_a_collapsed_step_stops_with_a_message_instead_of_running_for_hours",
    ),
    "tests/unit/test_open_engine.py": (
        "test_controller_with_its_own_state_matches_its_transcription",
        "test_extended_observer_with_one_more_state_matches_its_transcription",
        "test_kernel_type_error_is_traced_to_the_component",
        "test_sigma_modified_law_reading_the_error_matches_its_transcription",
        "test_the_documented_own_observer_example_runs",
    ),
    "tests/unit/test_reference_set.py": (
        "test_bounds_hold_far_beyond_any_horizon",
        "test_closed_form_trajectory_equals_the_integrated_one",
    ),
    "tests/unit/test_roles.py": (
        "test_an_extended_observer_runs_in_the_scenario_and_its_views_follow",
        "test_the_command_line_takes_the_observer",
    ),
    "tests/unit/test_sampled.py": (
        "test_dynamic_extension_holds_v_and_integrates_it",
        "test_sample_calls_run_in_data_order_with_fresh_signals",
        "test_u_is_held_between_samples_and_changes_only_at_k_Ts",
    ),
    "tests/unit/test_sliding.py": (
        "test_a_second_plant_relative_degree_n_with_a_triangular_inverse",
        "test_an_affine_scenario_file_builds_the_same_loop_as_the_built_in_scenario",
        "test_newton_inverse_in_the_loop_equals_the_symbolic_loop",
        "test_newton_inverse_kernel_equals_the_symbolic_one",
    ),
    "tests/unit/test_spawn.py": (
        "test_pickled_loop_simulates_identically_in_a_spawned_process",
    ),
    "tests/unit/test_sweep_cases.py": (
        "test_cases_run_in_order_with_unset_parameters_at_their_resolved_values",
    ),
    "tests/unit/test_sweep.py": (
        "test_a_1000_run_sweep_agrees_with_every_run_done_one_by_one",
        "test_a_sliding_sweep_adds_the_chattering_of_each_run",
        "test_dask_local_cluster_gives_the_same_table",
        "test_process_pool_gives_the_same_table",
    ),
    "tests/unit/test_switches.py": (
        "test_a_loop_without_switches_runs_as_before",
        "test_a_pulse_inside_one_step_is_found_and_integrated",
        "test_a_rejected_retry_does_not_return_to_the_full_step",
        "test_a_run_of_retries_ends",
        "test_scenario_files_and_sweeps_take_the_setting",
    ),
    "tests/unit/test_time_events.py": (
        "test_steps_stop_on_the_declared_jumps",
    ),
}


def pytest_collection_modifyitems(config, items):
    for item in items:
        path = item.nodeid.split("::")[0]
        if item.originalname in SLOW_TESTS.get(path, ()):
            item.add_marker(pytest.mark.slow)


#: What every worker would otherwise compile at the same moment in a fresh checkout: the
#: integration driver (about 20 s, once per installation) and the batch runner's compiled
#: loop. Each in its own process, side by side, before the workers start; afterwards every
#: worker loads them from the package's cache (a warm checkout: about 1 s here).
_PREWARM = (
    "from adaptctl.sim.simulate import warm_up; warm_up()",
    "from adaptctl.scenarios import get\n"
    "from adaptctl.sim import simulate_batch\n"
    "s, _ = get('khalil-ex1-known-c').build({'T': '0.01'})\n"
    "p = s.loop.params(s.params)\n"
    "simulate_batch(s.loop, 0.01, params=[p, p])\n",
)


def pytest_configure(config):
    # the controller of a parallel run (pytest-xdist's -n), before it starts the workers
    if hasattr(config, "workerinput") or not getattr(config.option, "numprocesses", None):
        return
    import subprocess
    import sys

    procs = [subprocess.Popen([sys.executable, "-c", code], stdout=subprocess.DEVNULL,
                              stderr=subprocess.DEVNULL) for code in _PREWARM]
    for p in procs:  # a failure here is the tests' to report, with its message
        p.wait()
