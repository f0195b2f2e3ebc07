"""Shared test fixtures, the two tiers, and one XLA compilation cache for the whole run.

Tiers. ``pytest`` runs everything (what CI runs); ``pytest -m "not slow"`` is the fast tier
for the development loop: every test file keeps its unit tests there, and what it leaves
out are the end-to-end runs (subprocesses of the CLI, notebooks, multi-process and
two-device runs, the docs build) and the longest numerical comparisons, listed in
``SLOW`` below by their measured time (cold compilation cache, 2 cores) or marked
``@pytest.mark.slow`` in their file.

Many programs are compiled more than once in a run: by both pytest-xdist workers, and by
the command-line, notebook and multi-process tests, each a fresh Python process. JAX's
persistent compilation cache (set here, before ``jax`` is imported, and inherited by every
subprocess through the environment) lets the later ones load the compiled program instead
(measured: a four-link walker's Moreau loop 16.7 s -> 3.6 s on its second compile). The
cache keys include the program, the JAX version and the flags, so a cached executable is
the one a fresh compile would give. ``JAXBASIN_TEST_CACHE=0`` switches it off.
"""

import os
from pathlib import Path

if os.environ.get("JAXBASIN_TEST_CACHE", "1") != "0":
    _cache = Path(__file__).resolve().parent.parent / ".pytest_cache" / "jax-compilation"
    os.environ.setdefault("JAX_COMPILATION_CACHE_DIR", str(_cache))
    os.environ.setdefault("JAX_PERSISTENT_CACHE_MIN_COMPILE_TIME_SECS", "0.5")

import jax  # noqa: E402
import pytest  # noqa: E402

#: Tests (file, or file::test-name prefix) of the slow tier: each takes from about 15 s to
#: 2 minutes with a cold compilation cache on 2 cores.
SLOW = (
    "tests/test_notebooks.py",
    "tests/test_distributed.py",
    "tests/test_sharding.py",
    "tests/test_learning.py::test_cli_ctrl_c_then_resume_equals_an_uninterrupted_run",
    "tests/test_cli_errors.py::test_checkpoints_are_never_discarded_and_resume_extends",
    "tests/test_cli_errors.py::test_repeated_ctrl_c_ends_quietly",
    "tests/test_new_system.py::test_learned_and_swept_through_the_cli",
    "tests/test_new_system.py::test_learned_and_swept_through_the_public_api",
    "tests/test_new_system.py::test_a_copied_system_package_runs_every_command_of_its_plans",
    "tests/test_docs_build.py::test_site_and_api_reference_build_strict",
    "tests/test_multi_surface.py::test_cli_connect_json_and_cache",
    "tests/test_multi_surface.py::test_random_verdicts_against_brute_force",
    "tests/test_multi_surface.py::test_switch_basins_xdx_and_plots",
    "tests/test_cli_walkers.py::test_gait_compass_contact_near_the_ode_gait",
    "tests/test_cli_walkers.py::test_simulate_four_link_stands_at_rest",
    "tests/test_bench_walkers.py::test_multilink_benches_end_to_end",
    "tests/test_bench_walkers.py::test_compass_contact_bench_end_to_end",
    "tests/test_bench_walkers.py::test_twin_decision_equals_the_task_step",
    "tests/test_events_under_torque.py::test_actuated_replay_agrees_with_scipy",
    "tests/test_cli_fuzz.py::test_random_option_values_never_end_in_a_traceback",
    "tests/test_transitions.py::test_cli_multi_surface_ball",
    "tests/test_cli.py::test_bench_multi_surface_ball_json_and_table",
    "tests/test_multilink.py::test_lying_flat_converges_with_six_closed_contacts",
    "tests/test_multilink.py::test_vmap_equals_the_per_instance_loop",
    "tests/test_tasks.py::test_decisions_at_heel_strike_match_scipy_and_converge",
    "tests/test_verified.py::test_batched_read_out_equals_the_sequential_loop",
    # numerical comparisons of 10-30 s each (cold): their files keep faster tests of the
    # same code in the fast tier
    "tests/test_bench_walkers.py::test_numpy_twin_equals_the_jax_stepper",
    "tests/test_compass_contact.py::test_energy_conserved_in_stance_and_in_flight",
    "tests/test_compass_contact.py::test_vmap_over_thousands_equals_the_per_instance_loop",
    "tests/test_compass_contact.py::test_located_strike_makes_the_step_map_continuous",
    "tests/test_balance.py::test_walker_configuration_is_read_from_impulses",
    "tests/test_systems.py::test_vmap_over_10k_states_equals_the_per_state_loop",
    "tests/test_multi_surface.py::test_learned_cycle_heights_match_analytic",
    "tests/test_multi_surface.py::test_issue_cases_with_the_integrator",
    "tests/test_multi_surface.py::test_apex_flight_is_the_integrator_flight",
    "tests/test_baselines.py::test_numpy_mtable_equals_jax_learner[integrator-2-64-1024-1024]",
    "tests/test_multilink.py::test_energy_in_free_flight_is_conserved_to_first_order",
    "tests/test_connectivity.py::test_random_tables_match_set_oracle[False-0]",
    "tests/test_cli_errors.py::test_sweep_warns_about_few_rounds",
    "tests/test_two_carts.py::test_m_tables_on_the_time_stepped_carts_through_the_m_engine",
    "tests/test_balance.py::test_mode_task_matches_sequential_rule",
)


def pytest_collection_modifyitems(config, items):
    """Mark the ``SLOW`` tests (the fast tier deselects them with ``-m "not slow"``)."""
    for item in items:
        node = item.nodeid
        if any(node == s or node.startswith(s + "::") or node.startswith(s + "[")
               or (s.count("::") and node.startswith(s)) for s in SLOW):
            item.add_marker(pytest.mark.slow)


@pytest.fixture
def x64():
    """Run a test in float64 (references at 1e-10 need it); restores float32 afterwards."""
    with jax.enable_x64(True):
        yield
