"""The registered ``mpc-rows`` policy: the MPC with the safety layer's rules as QP constraints."""
import pytest

from catchme.eval.harness import policies
from catchme.eval.harness.protocols import PROTOCOLS


@pytest.mark.parametrize("protocol, variant", [("avoid-stop", "avoid"), ("open-space", "full"), ("maze", "avoid")])
@pytest.mark.parametrize("name, rows", [("mpc", False), ("mpc-rows", True)])
def test_mpc_rows_sets_the_layer_rows_only(protocol, variant, name, rows):
    cell = PROTOCOLS[protocol].make_cells(policy=name)[0]
    pol = policies.build_policy(cell)
    assert pol.settings.constraints.layer_rows is rows and pol.variant == variant
    entry = policies.entry_for(cell)
    assert entry.settings(cell)["settings"]["constraints"]["layer_rows"] is rows
