"""A run that blows up between two of the runner's checks ends with a diagnosis, never a crash."""
from conftest import simulate


def test_taylor2_newtons_cradle_reports_divergence_instead_of_crashing():
    """taylor2 gains energy on an undamped oscillation; on the cradle the state became infinite
    within the first 0.5 s, the contact grid then indexed cells out of bounds and the process
    died (segmentation fault). Now the run reports `diverged` with a message."""
    model, st, out = simulate("newtons_cradle.yaml", integrator="taylor2")
    assert out.status == "diverged"
    assert "non-finite" in out.message or "energy" in out.message


def test_a_rodless_divergence_names_the_contact_step_not_an_infinite_limit():
    """Two discs and a dt of 1e308 s: no rod bounds the step, so the message gives the contacts'
    step (what dt: auto would use), never "stable limit inf s"."""
    from engine.stability import auto_dt
    model, st, out = simulate("collision_iv.yaml", dt=1e308)
    assert out.status == "diverged"
    assert "inf s" not in out.message
    assert "no rod limits the step" in out.message
    assert f"{auto_dt(model, st.effects, 0.2):.3g} s" in out.message
