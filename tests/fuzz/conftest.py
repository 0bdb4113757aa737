"""Hypothesis profiles of the reader fuzz tests (registered here only, not in the global conftest).

``fuzz-ci`` (the default) runs 300 cases per test (each test fuzzes one to three readers);
``fuzz-soak`` is the measurement (``scripts/fuzz_readers.py``). ``BYOGG_FUZZ_EXAMPLES=N`` sets the
cases per test of either. The tests take their settings from :data:`fuzz_harness.FUZZ`, so loading
these profiles changes no other test of the suite.
"""

from __future__ import annotations

from hypothesis import HealthCheck, Phase, settings

# no "explain" phase: it replays a failing case under sys.settrace, many times slower, past the time bound
_PHASES = (Phase.explicit, Phase.reuse, Phase.generate, Phase.target, Phase.shrink)
_COMMON = dict(deadline=None, database=None, derandomize=False, print_blob=True, phases=_PHASES,
               suppress_health_check=[HealthCheck.too_slow, HealthCheck.data_too_large,
                                      HealthCheck.function_scoped_fixture, HealthCheck.filter_too_much])
settings.register_profile("fuzz-ci", max_examples=300, **_COMMON)
settings.register_profile("fuzz-soak", max_examples=10_000, **_COMMON)
