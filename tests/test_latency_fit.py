"""catchme.eval.studies.latency_fit: the zero crossing, the scenario edit and the table."""
import math

import pytest

from catchme.eval.studies import latency_fit as L


@pytest.mark.parametrize("lat, med, want", [
    ((0.0, 0.1), (0.02, -0.02), 0.05),             # linear between grid points
    ((0.0, 0.1, 0.2), (0.05, 0.01, -0.03), 0.125),  # the first crossing
    ((0.0, 0.1), (0.02, 0.01), None),               # no crossing on the grid
    ((0.0, 0.1, 0.2), (0.02, 0.0, -0.01), 0.1),     # exactly on a grid point
])
def test_zero_crossing(lat, med, want):
    got = L.zero_crossing(lat, med)
    assert (got is None) if want is None else got == pytest.approx(want)


def test_with_latency_appends_a_randomise_table():
    text = L.with_latency('name = "x"\n', 0.05)
    assert text.endswith("[randomise]\nlatency = 0.05\n")
    with pytest.raises(ValueError, match="already"):
        L.with_latency(text, 0.02)


def test_fit_table_holds_out_the_other_group():
    errs = {"a": {0.0: [0.02], 0.1: [-0.02]}, "b": {0.0: [0.0], 0.1: [-0.04]}}
    lines, fits = L.fit_table(errs, {"a": {0.0: [1, 3], 0.1: [2, 3]}, "b": {0.0: [0, 3], 0.1: [3, 3]}},
                              {"a": (1, 1), "b": (0, 1)})
    assert fits == pytest.approx({"a": 0.05, "b": 0.0})
    row = next(x for x in lines if x.startswith("| a | 0.050"))
    assert row.endswith("| b | -0.020 |")  # b's error at a's fit
    assert any("2 of 3" in x for x in lines)
    assert not any(math.isnan(f) for f in fits.values())
