"""A run that blows up between two of the runner's checks ends with a diagnosis, never a crash."""
from conftest import load, simulate


def test_taylor2_newtons_cradle_reports_divergence_instead_of_crashing():
    """taylor2 gains energy unless dt ≤ 2C/k (docs/numerics.md); on the cradle at verlet's auto
    step (20× that) the state became infinite within the first 0.5 s, the contact grid then
    indexed cells out of bounds and the process died (segmentation fault). Now the run reports
    `diverged`, located at a step, with finite numbers; at taylor2's own auto step it completes."""
    import numpy as np
    from engine.run.stability import auto_dt
    model = load("newtons_cradle.yaml")
    from engine.model.model import build_model
    m = build_model(model)
    dt = auto_dt(m, frozenset({"rods", "damping", "collisions", "gravity"}), 3.0, "verlet")
    model, st, out = simulate("newtons_cradle.yaml", integrator="taylor2", dt=dt)
    assert out.status == "diverged"
    assert "at step" in out.message and out.steps > 0
    assert np.isfinite(out.state.x).all() and np.isfinite(out.state.v).all()
    model, st, out = simulate("newtons_cradle.yaml", integrator="taylor2", duration=0.3)
    assert out.status == "completed"


def test_a_rodless_divergence_names_the_contact_step_not_an_infinite_limit():
    """Two discs and a dt of 1e308 s: no rod bounds the step, so the message gives the contacts'
    step (what dt: auto would use), never "stable limit inf s"."""
    from engine.run.stability import auto_dt
    model, st, out = simulate("collision_iv.yaml", dt=1e308)
    assert out.status == "diverged"
    assert "inf s" not in out.message
    assert "no rod limits the step" in out.message
    assert f"{auto_dt(model, st.effects, 0.2):.3g} s" in out.message
