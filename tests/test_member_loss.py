"""`fpm lesson SCENE --remove ROD`: sudden member loss against the SDOF closed form and the exact
static solve (tools/member_loss_cmd.py, engine/lessons/member_loss.py, docs/dynamics.md)."""
import json
import math

import numpy as np
import pytest

from engine.analysis import statics
from engine.lessons.member_loss import sdof_amplification
from engine.model.model import build_model
from engine.run.runner import settings_for
from engine.model.scene import load_scene

# A node N (10 kg) hung from three pins by rods of EA = 1e7 N: AN and CN at 45°, BN vertical.
# The load is vertical and the structure symmetric, so after BN is cut the motion is the one
# vertical mode of AN + CN: an SDOF system, k = 2·(EA/√2)·cos²45° = EA/√2, c = 2·C·cos²45° = C,
# ζ = C / (2·m·ω), ω = √(k/m) = 840.9 rad/s. C = 336.4 N s/m gives ζ = 0.0200.
# N starts where the intact structure holds 100 N at rest (u = 100 N / (EA·(1 + 1/√2)) below
# its unstrained place, the rest lengths those of the unstrained rods): the cut can come at once.
NODE = """
format: fpm-scene/1
name: Three-rod node
simulation: {{dt: {dt}, duration: {duration}}}
materials:
  steel: {{EA: 1.0e7, damping: 336.4}}
particles:
  - {{id: A, pos: [-1.0, 1.0], support: [x, y]}}
  - {{id: B, pos: [0.0, 1.0], support: [x, y]}}
  - {{id: C, pos: [1.0, 1.0], support: [x, y]}}
  - {{id: N, pos: [0.0, -5.857864376269049e-06], mass: 10.0}}
rods:
  - {{id: AN, nodes: [A, N], material: steel, rest_length: 1.4142135623730951}}
  - {{id: BN, nodes: [B, N], material: steel, rest_length: 1.0}}
  - {{id: CN, nodes: [C, N], material: steel, rest_length: 1.4142135623730951}}
loads:
  - {{node: N, force: [0, -100.0]}}
"""
EA, M, C = 1.0e7, 10.0, 336.4


def node_scene(dt=8.0e-5, duration=0.015):
    return load_scene("node.yaml", text=NODE.format(dt=dt, duration=duration))


AT = 0.005      # the cut [s]


def cut(duration, samples):
    from tools.member_loss_cmd import run_member_loss
    scene = node_scene(duration=duration)
    model = build_model(scene)
    model = model.with_changes(events=((AT, model.rod_ids.index("BN")),))
    st = settings_for(scene, model)
    return model, run_member_loss(model, st, "BN", AT, samples=samples)


@pytest.fixture(scope="module")
def first_swing():
    """The first 10 ms after the cut (the peak at half a damped period, 3.7 ms), every step."""
    return cut(AT + 0.01, 4000)


def test_lightly_damped_cut_against_the_sdof_closed_form(first_swing):
    model, res = first_swing
    omega = math.sqrt(EA / math.sqrt(2) / M)
    zeta = C / (2 * M * omega)
    assert zeta == pytest.approx(0.0200, abs=1e-4)
    closed = 1 + math.exp(-math.pi * zeta / math.sqrt(1 - zeta ** 2))      # 1.9391
    assert sdof_amplification(zeta) == pytest.approx(closed, rel=1e-14)
    info, doc = res["info"], res["doc"]
    # the lesson's own modal estimate finds this mode and this ζ (about the start's geometry,
    # 6e-6 m below the unstrained one: O(ε) = 1e-5 off the hand values)
    assert info["omega"] == pytest.approx(omega, rel=3e-5)
    assert info["zeta"] == pytest.approx(zeta, rel=3e-5)
    assert info["share"] == pytest.approx(1.0, abs=1e-9)
    # The run's amplification. Error budget: Verlet's frequency and damping errors are
    # O((ω·dt)²) = 4.5e-3 relative, which moves 1 + exp(−πζ) by ~ πζ·4.5e-3·0.94 ≈ 3e-4 at
    # most; the peak between samples (every step, 0.067 rad of phase) refined by a parabola:
    # ~ 0.067⁴/48 ≈ 4e-7; the exact geometry at strain 1e-5 (the start is the LINEAR rest
    # state, the cut's change is linear): ~ 5e-5. The tolerance 5e-4 still resolves the
    # damping's effect (it lowers the ratio from 2 by 0.061) to 1%.
    for rid in ("AN", "CN"):
        assert doc["rods"][rid]["amplification"] == pytest.approx(closed, abs=5e-4)
    # the removed rod: its force goes to 0 and stays there
    bn = doc["rods"]["BN"]
    assert bn["after_static"] == 0.0 and bn["peak"] == 0.0 and bn["amplification"] == 1.0


def test_before_after_and_settled_forces_against_the_exact_solve():
    # 1 s after the cut (e^(−16.8) of the oscillation left), 100 samples are enough
    model, res = cut(AT + 1.0, 100)
    doc, forces, times = res["doc"], res["forces"], res["times"]
    F = model.external_force(AT)
    intact = statics.solve(model, F=F)["N"]
    without = statics.solve(model, F=F, rods=[0, 2])["N"]
    # hand values: intact, BN takes k_B/(k_B + k_AC) of 100 N, k_B = EA, k_AC = EA/√2
    share = 1 / (1 + 1 / math.sqrt(2))
    # (linear solves about the pre-strained start: the geometry's O(ε) = 1e-5 off the hand values)
    assert intact[1] == pytest.approx(100 * share, rel=3e-5)
    assert without[0] == pytest.approx(100 / math.sqrt(2), rel=3e-5)
    for j, rid in enumerate(model.rod_ids):
        assert doc["rods"][rid]["before"] == intact[j]
        assert doc["rods"][rid]["after_static"] == without[j]
    # just before the cut the run sits on the intact statics, at the end on the statics without
    # BN; both to the geometry's ~5·ε = 5e-5 of the forces
    k_before = np.flatnonzero(times < AT)[-1]
    assert np.abs(forces[k_before] - intact).max() < 1e-4 * 100
    assert np.abs(res["outcome"].derived["rod_force"] - without).max() < 1e-4 * 100
    assert res["outcome"].status == "completed"


def test_the_command_writes_the_file_and_the_picture(tmp_path):
    from tools.cli import main
    p = tmp_path / "node.yaml"
    p.write_text(NODE.format(dt=8.0e-5, duration=0.02))
    out = tmp_path / "loss"
    assert main(["lesson", str(p), "--remove", "BN", "--at", "0.005", "-o", str(out)]) == 0
    doc = json.loads((out / "member_loss.json").read_text())
    assert list(doc) == ["format", "rod", "at", "rods"]
    assert doc["format"] == "fpm-member-loss/1" and doc["rod"] == "BN" and doc["at"] == 0.005
    assert set(doc["rods"]) == {"AN", "BN", "CN"}
    for row in doc["rods"].values():
        assert list(row) == ["before", "after_static", "peak", "amplification"]
    from PIL import Image
    im = Image.open(out / "member_loss.png")
    assert im.size[0] > 600 and im.size[1] > 600
    # bad input: exit 2, nothing written
    bad = tmp_path / "bad"
    assert main(["lesson", str(p), "--remove", "XY", "-o", str(bad)]) == 2
    assert main(["lesson", str(p), "--remove", "BN", "--at", "5", "-o", str(bad)]) == 2
    assert not bad.exists() or not any(bad.iterdir())


def test_a_loss_that_leaves_a_mechanism_has_no_static_after():
    from tools.member_loss_cmd import run_member_loss
    # the node on AN and CN only; without AN it hangs from CN alone and can swing about C
    text = NODE.format(dt=8.0e-5, duration=0.05).replace("  - {id: BN, nodes: [B, N], material: steel, rest_length: 1.0}\n", "")
    scene = load_scene("v.yaml", text=text)
    model = build_model(scene)
    assert model.rod_ids == ["AN", "CN"]
    model = model.with_changes(events=((0.02, 0),))
    st = settings_for(scene, model)
    res = run_member_loss(model, st, "AN", 0.02, samples=50)
    assert res["info"]["mechanism"] and res["info"]["zeta"] is None
    assert all(v["after_static"] is None and v["amplification"] is None for v in res["doc"]["rods"].values())
    assert any("without rod AN" in w for w in st.warnings)
