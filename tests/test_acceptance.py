"""Every bundled scenario's checks, counted apart.

* ``[regression]`` pins (measured outputs of this code): one test per
  (scenario, variant, model); a pin that moves fails here.
* ``[validation]`` checks (criteria from the paper or physics): the physics
  checks of the kinematic model must hold (the model is eq. (1) integrated
  exactly); the paper's criteria and the FDM's physics are findings about the
  law, counted in the report, and here only required to be evaluated.

Add a scenario file with a ``[regression]`` block to scenarios/ and it is checked here.
"""
import pytest

from fwca_fdm.evaluation.metrics import check_expectations, check_validation
from fwca_fdm.evaluation.runner import run_and_measure
from fwca_fdm.law.variants import get_variant
from fwca_fdm.scenario.files import bundled_scenarios, load_scenario


def _cases():
    for path in bundled_scenarios():
        sc = load_scenario(path)
        for (variant, model) in sorted(sc.regression):
            yield pytest.param(path, variant, model, id=f"{sc.name}-{variant}-{model}",
                               marks=[pytest.mark.fdm] if model == "fdm" else [])


@pytest.mark.parametrize("path,variant,model", list(_cases()))
def test_regression_pins_and_validation(path, variant, model):
    sc = load_scenario(path)
    v = get_variant(variant)
    _, metrics = run_and_measure(sc, model, v)
    failures = check_expectations(metrics, sc.regression[(variant, model)])
    assert not failures, f"{sc.name} [{variant}/{model}] regression: " + "; ".join(failures)
    checks = check_validation(metrics, sc.validation, sc.params.omega_max_rps, avoidance=v.avoidance)
    kinds = {c["kind"] for c in checks}
    assert "physics" in kinds
    if v.avoidance and sc.validation.separation_kept:
        assert "paper" in kinds
    if model == "kinematic":
        bad = [c for c in checks if c["kind"] == "physics" and not c["holds"]]
        assert not bad, f"{sc.name} [{variant}/kinematic] physics: {bad}"


def test_every_bundled_scenario_has_pins_for_both_models():
    for path in bundled_scenarios():
        models = {m for (_, m) in load_scenario(path).regression}
        assert models == {"kinematic", "fdm"}, path.name
