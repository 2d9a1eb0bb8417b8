"""A run that blows up between two of the runner's checks ends with a diagnosis, never a crash."""
from conftest import simulate


def test_taylor2_newtons_cradle_reports_divergence_instead_of_crashing():
    """taylor2 gains energy on an undamped oscillation; on the cradle the state became infinite
    within the first 0.5 s, the contact grid then indexed cells out of bounds and the process
    died (segmentation fault). Now the run reports `diverged` with a message."""
    model, st, out = simulate("newtons_cradle.yaml", integrator="taylor2")
    assert out.status == "diverged"
    assert "non-finite" in out.message or "energy" in out.message
