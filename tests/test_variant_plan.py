"""Variant plans: a variant's motion never depends on its batch, and a saved scene rebuilds exactly
what the designer approved (the studio's own document, closed, reopened and exported), even when
the goal net computes other last bits (another CPU family, simulated). Old files open with a note;
bad plans are refused one variant at a time, naming the variant and the field."""

from __future__ import annotations

import copy
import json
import os

import pytest
import torch

if not (os.environ.get("DISPLAY") or os.environ.get("WAYLAND_DISPLAY")):
    os.environ.setdefault("QT_QPA_PLATFORM", "offscreen")  # the document model needs no window

from toho_core import scenefile as sf
from toho_core.body.skeleton import JOINT_INDEX
from toho_core.cli import main
from toho_core.errors import InputError
from toho_core.export import load_takes
from toho_core.export.amass import load_amass_npz
from toho_core.export.inputs import LegacySceneWarning, SceneMismatchWarning
from toho_core.geometry.rotations import rot6d_to_matrix
from toho_core.motion.timing import TimingCurve
from toho_core.paths import asset
from toho_core.pipeline import Pipeline
from toho_core.scene import HumanSpec, Scene
from toho_core.variant import PLAN_VERSION, PlanError, Variant, VariantPlan

pytestmark = pytest.mark.skipif(
    not all((asset("weights") / f).is_file() for f in ("sampler.pt", "goalnet.pt", "inbetween.pt")),
    reason="no trained weights in assets/weights")

BETAS = (0.8, -0.5, 0.3, 0.1, -0.2, 0.0, 0.4, 0.0, 0.0, -0.3)
TRACKS = ("pose", "transl", "obj_transl", "obj_rot")


@pytest.fixture(scope="module")
def pipe():
    return Pipeline.load()


@pytest.fixture()
def shared_pipeline(pipe, monkeypatch):
    """Pipeline.load() returns the module's pipeline (as a fresh process would load it)."""
    monkeypatch.setattr(Pipeline, "load", classmethod(lambda cls, *a, **k: pipe))
    return pipe


def _scene() -> Scene:
    return Scene(task="pour", human=HumanSpec(betas=BETAS, position=(0.5, -2.0), heading=0.3))


def _diff(a, b) -> float:
    """Largest difference of the joint rotations (as matrices: a file stores them normalised),
    the root and the object tracks."""
    rot = lambda t: rot6d_to_matrix(t.pose.double())
    return max([float((rot(a) - rot(b)).abs().max())]
               + [float((getattr(a, k).double() - getattr(b, k).double()).abs().max()) for k in TRACKS[1:]])


def test_a_variant_is_the_same_alone_in_a_batch_and_in_any_order(pipe):
    s = _scene()
    vs = pipe.sample_variants(s, 4, 11)
    assert [v.latent for v in vs[:1]] == [v.latent for v in pipe.sample_variants(s, 1, 11)]
    full = pipe.generate_variants(s, vs)
    alone = [pipe.generate_variants(s, [v])[0] for v in vs]
    rev = pipe.generate_variants(s, vs[::-1])[::-1]
    for a, b, c in zip(full, alone, rev):
        assert a.plan.to_dict() == b.plan.to_dict() == c.plan.to_dict()
        ta, tb, tc = a.render(), b.render(), c.render()
        for k in TRACKS:
            assert torch.equal(getattr(ta, k), getattr(tb, k)) and torch.equal(getattr(ta, k), getattr(tc, k))
    # and a variant rebuilt from its plan is the generated one, bit for bit
    v = copy.deepcopy(vs[2])
    v.plan = VariantPlan.from_dict(json.loads(json.dumps(full[2].plan.to_dict())))
    assert _diff(pipe.generate_variants(s, [v])[0].render(), full[2].render()) == 0.0


def test_generate_variants_1_and_3_give_the_same_first_variant(tmp_path, shared_pipeline, capsys):
    reports = {}
    for n in (1, 3):
        out, rep = tmp_path / f"g{n}.npz", tmp_path / f"r{n}.json"
        assert main(["generate", "--task", "drink", "--variants", str(n), "--seed", "4", "--frames", "30",
                     "--betas", "0.5", "-0.4", "--out", str(out), "--report", str(rep)]) == 0
        reports[n] = json.loads(rep.read_text())["variants"][0]
        reports[n].pop("stage_s")
    assert reports[1] == reports[3]
    a = load_amass_npz(tmp_path / "g1.npz", body=shared_pipeline.body)
    b = load_amass_npz(tmp_path / "g3_variant_1.npz", body=shared_pipeline.body)
    assert _diff(a, b) == 0.0


def test_generate_no_plant_feet_gives_the_networks_own_legs(tmp_path, shared_pipeline, pipe):
    """--no-plant-feet renders the same variant without foot planting: the legs change, the
    report says so, and the file equals the Interaction rendered with plant_feet=False."""
    out = {}
    for flag in ([], ["--no-plant-feet"]):
        f, rep = tmp_path / f"g{len(flag)}.npz", tmp_path / f"r{len(flag)}.json"
        assert main(["generate", "--task", "drink", "--seed", "2", "--frames", "40", "--out", str(f),
                     "--report", str(rep), *flag]) == 0
        out[bool(flag)] = (load_amass_npz(f, body=pipe.body), json.loads(rep.read_text()))
    (planted, rep_p), (free, rep_f) = out[False], out[True]
    assert rep_p["plant_feet"] is True and rep_f["plant_feet"] is False
    legs = [JOINT_INDEX[f"{side}_{j}"] for side in ("left", "right") for j in ("hip", "knee", "ankle", "foot")]
    assert float((planted.pose[:, legs] - free.pose[:, legs]).abs().max()) > 1e-3
    from toho_core.shorthand import scene_from_shorthand
    inter = pipe.generate(scene_from_shorthand("drink"), 1, 2)[0]    # the CLI's scene
    want = inter.render(40, None, 30.0, plant_feet=False)
    assert float((rot6d_to_matrix(free.pose) - rot6d_to_matrix(want.pose)).abs().max()) < 1e-4  # npz: axis-angle


def _studio(pipe, qtbot):
    from app.qt.document import Document
    from app.workers import Generator, PipelineHost
    doc = Document()
    doc.set_body(pipe.body)
    gen = Generator(doc, PipelineHost(loader=lambda: pipe), use_process=False)
    return doc, gen


def test_studio_scene_saved_reopened_and_exported_is_the_studio_take(pipe, shared_pipeline, qtbot,
                                                                      tmp_path, recwarn):
    from app.model import files
    doc, gen = _studio(pipe, qtbot)
    doc.set_scene(_scene())
    with qtbot.waitSignal(gen.allDone, timeout=120000):
        gen.sample(3, seed=5)                       # one job of three
    with qtbot.waitSignal(gen.allDone, timeout=120000):
        gen.reroll(doc.variants[1].uid)             # a job of one
    doc.apply_preset("ease-in-out")
    doc.set_frames(n_frames=48)
    studio = {v.name: doc.take(v.uid) for v in doc.variants}
    assert all(v.plan is not None for v in doc.variants)
    path = files.save_document(doc, tmp_path / "approved.toho.json")
    # reopened in a fresh studio document: rebuilt from the plans, bit for bit
    doc2, gen2 = _studio(pipe, qtbot)
    messages = []
    doc2.message.connect(messages.append)
    files.open_document(doc2, path)
    assert messages == []
    with qtbot.waitSignal(gen2.allDone, timeout=120000):
        gen2.generate()
    for v in doc2.variants:
        assert _diff(doc2.take(v.uid), studio[v.name]) == 0.0
    # and `toho export` of the closed file
    out = tmp_path / "x.npz"
    assert main(["export", str(path), "--variant", "all", "--out", str(out)]) == 0
    assert not [w for w in recwarn if issubclass(w.category, (SceneMismatchWarning, LegacySceneWarning))]
    for v in doc.variants:
        t = load_amass_npz(tmp_path / f"x_{v.name.replace(' ', '_')}.npz", body=pipe.body)
        assert t.n_frames == 48 and _diff(t, studio[v.name]) < 1e-5


def test_saved_scenes_export_identically_when_the_goal_net_rounds_otherwise(pipe, shared_pipeline,
                                                                            tmp_path, monkeypatch):
    """Another CPU family computes other last bits in the goal net: a regeneration gives another
    grasp (the refinement amplifies 1e-6), but a saved scene exports what was saved."""
    s = _scene()
    vs = pipe.sample_variants(s, 2, 21)
    inters = pipe.generate_variants(s, vs)
    for i, (v, inter) in enumerate(zip(vs, inters)):
        v.uid, v.name, v.plan = f"u{i}", f"Variant {i + 1}", inter.plan
    timing = TimingCurve.preset("uniform")
    refs = {v.name: inter.render(40, timing, 30.0) for v, inter in zip(vs, inters)}
    path = tmp_path / "s.toho.json"
    path.write_text(json.dumps(sf.scene_file_dict(s, vs, n_frames=40, body=pipe.body.model_id(),
                                                  fingerprints={v.uid: sf.take_fingerprint(refs[v.name])
                                                                for v in vs})))
    orig = pipe.goalnet.generate

    def other_cpu(*a, **k):
        out, z = orig(*a, **k)
        out.pose = out.pose + 1e-6
        return out, z
    monkeypatch.setattr(pipe.goalnet, "generate", other_cpu)
    regenerated = pipe.generate_variants(s, [v.without_plan() for v in vs])
    assert max(float((r.plan.grasp_pose - i.plan.grasp_pose).abs().max())
               for r, i in zip(regenerated, inters)) > 0           # the chaos the plans guard against
    for t in load_takes(path, variant="all"):
        assert _diff(t, refs[t.name]) == 0.0


def _saved(pipe, tmp_path, version: int = sf.FILE_VERSION) -> tuple[dict, list[Variant]]:
    s = Scene(task="lift")
    vs = pipe.sample_variants(s, 2, 3)
    for i, (v, inter) in enumerate(zip(vs, pipe.generate_variants(s, vs))):
        v.uid, v.name, v.plan = f"u{i}", f"Variant {i + 1}", inter.plan
    d = sf.scene_file_dict(s, vs, n_frames=30, body=pipe.body.model_id())
    if version == 1:
        d["version"] = 1
        for x in d["variants"]:
            del x["plan"]
    return d, vs


def test_an_old_version_file_loads_with_the_warning(pipe, shared_pipeline, tmp_path, qtbot, capsys):
    d, vs = _saved(pipe, tmp_path, version=1)
    path = tmp_path / "old.toho.json"
    path.write_text(json.dumps(d))
    state = sf.read_document_file(path)
    assert "older TOHO Studio (file version 1)" in state["legacy"]
    with pytest.warns(LegacySceneWarning, match="regenerated from their seeds"):
        takes = load_takes(path, variant="all")
    assert [t.name for t in takes] == ["Variant 1", "Variant 2"]
    from app.model import files
    doc, _ = _studio(pipe, qtbot)
    messages = []
    doc.message.connect(messages.append)
    files.open_document(doc, path)
    assert len(messages) == 1 and "regenerated from their seeds" in messages[0]
    assert "older TOHO Studio" in capsys.readouterr().err
    assert files.document_to_dict(doc)["version"] == sf.FILE_VERSION     # written as the new one


@pytest.mark.parametrize("field,edit,needle", [
    ("grasp_pose", lambda p: p.update(grasp_pose=p["grasp_pose"][:1]), r"plan.grasp_pose has shape \(1, 55, 6\)"),
    ("grasp_transl", lambda p: p["grasp_transl"][1].__setitem__(0, float("nan")), "plan.grasp_transl holds NaN"),
    ("version", lambda p: p.update(version=PLAN_VERSION + 1), "plan.version 2 was written by a newer"),
    ("goal_z", lambda p: p.update(goal_z="abc"), "plan.goal_z must be an array of numbers"),
    ("durations", lambda p: p.update(durations=[-1.0, 2.0]), "plan.durations must be two positive"),
])
def test_a_bad_plan_names_the_variant_and_the_field_and_the_rest_opens(pipe, shared_pipeline, tmp_path,
                                                                       qtbot, field, edit, needle):
    d, _ = _saved(pipe, tmp_path)
    edit(d["variants"][0]["plan"])
    path = tmp_path / "bad.toho.json"
    path.write_text(json.dumps(d))
    state = sf.read_document_file(path)
    assert set(state["plan_errors"]) == {"u0"}
    assert "variant 'Variant 1'" in state["plan_errors"]["u0"]
    assert state["variants"][0]["plan"] is None and state["variants"][1]["plan"] is not None
    with pytest.raises(InputError, match="variant 'Variant 1': " + needle):
        load_takes(path, variant="Variant 1")
    (t,) = load_takes(path, variant="Variant 2")                 # the rest of the scene still exports
    assert t.n_frames == 30
    from app.model import files
    doc, gen = _studio(pipe, qtbot)
    files.open_document(doc, path)
    assert doc.rt("u0").state == "failed" and needle.split(" ")[0] in doc.rt("u0").error
    assert doc.needs_generation() == ["u1"]                      # the approved take is not replaced


def test_a_plan_made_with_another_body_is_refused_by_name(pipe, shared_pipeline, tmp_path, qtbot):
    d, vs = _saved(pipe, tmp_path)
    d["variants"][1]["plan"]["body"] = "smplx-neutral-abcdef"
    path = tmp_path / "other_body.toho.json"
    path.write_text(json.dumps(d))
    with pytest.raises(PlanError, match=r"variant 'Variant 2': plan\.body is 'smplx-neutral-abcdef'"):
        load_takes(path, variant="all")
    assert load_takes(path, variant="Variant 1")[0].n_frames == 30
    from app.model import files
    doc, gen = _studio(pipe, qtbot)
    files.open_document(doc, path)
    with qtbot.waitSignal(gen.allDone, timeout=120000):
        gen.generate()
    assert doc.rt("u0").state == "ready"
    assert doc.rt("u1").state == "failed" and "plan.body" in doc.rt("u1").error
    with qtbot.waitSignal(gen.allDone, timeout=120000):
        gen.generate(["u1"])                                     # regenerated on purpose
    assert doc.rt("u1").state == "ready" and doc.variant("u1").plan.body == pipe.body.model_id()


def test_a_stale_plan_is_not_saved_and_a_plan_is_small(pipe, tmp_path):
    d, vs = _saved(pipe, tmp_path)
    size = len(json.dumps(d["variants"][0]["plan"]))
    assert size < 25_000                                         # 8 variants < 200 kB
    moved = Scene(task="lift")
    moved.object.position = (0.1, 0.8, 0.0)
    d2 = sf.scene_file_dict(moved, vs)
    assert all(x["plan"] is None for x in d2["variants"])


def test_studio_planted_feet_switch_rerenders_undoes_saves_and_exports(pipe, shared_pipeline, qtbot,
                                                                       tmp_path, recwarn):
    """The studio's "Planted feet" switch (issue #14): off shows the network's own legs (the
    Interaction rendered with plant_feet=False), undo brings the planted take back bit for bit,
    and the switch is saved with the scene, reopened and honoured by `toho export`."""
    from app.model import files
    doc, gen = _studio(pipe, qtbot)
    doc.set_scene(_scene())
    with qtbot.waitSignal(gen.allDone, timeout=120000):
        gen.sample(1, seed=3)
    doc.set_frames(n_frames=40)
    uid = doc.variants[0].uid
    inter = doc.rt(uid).interaction
    planted = doc.take(uid)
    assert doc.plant_feet is True
    doc.set_plant_feet(False)
    free = doc.take(uid)
    legs = [JOINT_INDEX[f"{s}_{j}"] for s in ("left", "right") for j in ("hip", "knee", "ankle")]
    assert float((free.pose[:, legs] - planted.pose[:, legs]).abs().max()) > 1e-3
    assert _diff(free, inter.render(40, doc.timing, doc.fps, with_contact=False, plant_feet=False)) == 0.0
    assert doc.undo_stack.undo_text() == "Planted feet off"
    doc.undo_stack.undo()
    assert doc.plant_feet is True and _diff(doc.take(uid), planted) == 0.0
    doc.undo_stack.redo()
    assert doc.plant_feet is False
    path = files.save_document(doc, tmp_path / "free.toho.json")
    assert json.loads(path.read_text())["plant_feet"] is False
    doc2, _ = _studio(pipe, qtbot)
    files.open_document(doc2, path)
    assert doc2.plant_feet is False
    out = tmp_path / "free.npz"
    assert main(["export", str(path), "--out", str(out)]) == 0
    assert not [w for w in recwarn if issubclass(w.category, (SceneMismatchWarning, LegacySceneWarning))]
    assert _diff(load_amass_npz(out, body=pipe.body), free) < 1e-5


def test_scene_file_plant_feet_defaults_on_and_must_be_a_bool():
    base = sf.scene_file_dict(Scene(), [])
    assert base["plant_feet"] is True
    d = dict(base)
    d.pop("plant_feet")
    assert sf.parse_document_dict(d)["plant_feet"] is True       # files written before the switch
    with pytest.raises(InputError, match="plant_feet"):
        sf.parse_document_dict({**base, "plant_feet": "no"})
