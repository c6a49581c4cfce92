"""The gravity report (``insbench budget --gravity``: ``studies.budget.gravity_rows`` and
``gravity_markdown``): on two of its scenarios shortened (``_short``), the compensated field's
share is the residual fraction squared of the uncompensated one's, both share one
field-free twin, and compensating can only leave a larger gyro."""

import pytest

from conftest import ROOT
from insbench import scenario
from insbench.studies import budget


#: the target of the shortened scenarios (the short alignment alone leaves about 1.2 nmi)
TARGET_NMI = 2.0


def _short(name):
    """A scenario of scenarios/gravity navigating 3 h after a 15 min alignment (the
    invariants below hold for any alignment; the 1 h one costs 4 times as much)."""
    sc = scenario.load(ROOT / "scenarios/gravity" / name).with_navigation(3.0)
    return sc.model_copy(update={"alignment": sc.alignment.model_copy(update={"duration_h": 0.25})})


@pytest.fixture(scope="module")
def rows():
    return budget.gravity_rows([(name, _short(name)) for name in
                                ("row4_open_ocean.yaml", "row4_open_ocean_compensated.yaml")],
                               target_nmi=TARGET_NMI)


def test_the_compensated_fields_share_is_the_fraction_squared(rows):
    """residual_fraction 0.2: the field's TRMS^2 is 0.04 of the uncompensated field's (the
    filter and the alignment do not model the field, so nothing else changes), exactly
    (1e-9); the twins without the field are the same scenario, so the same budget."""
    full, comp = rows
    assert comp["gravity_trms2_nmi2"] == pytest.approx(0.04 * full["gravity_trms2_nmi2"], rel=1e-9)
    assert comp["off"] is full["off"] and comp["gyro_off"] == full["gyro_off"]
    assert full["on"]["total_trms_nmi"] > comp["on"]["total_trms_nmi"] > full["off"]["total_trms_nmi"]


def test_the_gyro_a_target_leaves_grows_with_compensation(rows):
    """For the same target the field takes part of the budget: the gyro left with the
    field is smaller than without it, and larger once the field is compensated (values in
    deg/h; or, where the field alone exceeds the target, the solver's one line)."""
    full, comp = rows
    g = [r["gyro_on"] for r in (full, comp)] + [full["gyro_off"]]
    assert all(isinstance(v, dict) for v in g), g
    on, on_comp, off = (v["gyro_bias_dph"] for v in g)
    assert on < on_comp < off


def test_the_report_has_a_row_per_scenario_and_says_where_it_comes_from(rows):
    text = budget.gravity_markdown(rows, TARGET_NMI)
    assert "insbench budget --gravity" in text
    for r in rows:
        assert f"| {r['name']} | 3 |" in text


def test_scan_scales_the_fields_variance(rows):
    """``insbench scan``'s sensitivity has the field as a group (its sources' key): scaled
    by 1 it is the total, by 0.1 the total less 99 % of the field's share."""
    import numpy as np
    from insbench.studies import scan
    doc = rows[0]["on"]
    s = scan.sensitivity(doc, scales=[0.1, 1.0])
    total, share = doc["total_trms_nmi"] ** 2, rows[0]["gravity_trms2_nmi2"]
    assert s["gravity"][1] == pytest.approx(doc["total_trms_nmi"], rel=1e-12)
    assert s["gravity"][0] == pytest.approx(np.sqrt(total - 0.99 * share), rel=1e-12)
