"""``toho export`` of studio scene files (.toho.json): variants regenerated with the bundled weights.

One module-scoped scene (two sampled variants and a discarded one, a non-uniform timing curve,
40 frames at 24 fps, fingerprints as the studio saves them) is written without Qt, from the core's
``toho_core.scenefile``; the exports must reproduce the takes rendered when it was made.
"""

from __future__ import annotations

import dataclasses
import json

import pygltflib
import pytest
import torch
from test_export_gltf import _errors, gltf_validator  # noqa: F401 - the validator fixture

from toho_core import scenefile as sf
from toho_core.cli import main
from toho_core.errors import InputError
from toho_core.export import SceneMismatchWarning, load_amass_npz, load_takes
from toho_core.export.inputs import pick_variants, scene_frames
from toho_core.geometry.rotations import rot6d_to_matrix
from toho_core.motion.timing import TimingCurve
from toho_core.paths import asset
from toho_core.pipeline import Pipeline
from toho_core.scene import Scene

pytestmark = pytest.mark.skipif(
    not all((asset("weights") / f).is_file() for f in ("sampler.pt", "goalnet.pt", "inbetween.pt")),
    reason="no trained weights in assets/weights")

N, FPS = 40, 24.0


@pytest.fixture(scope="module")
def made(tmp_path_factory):
    """(path, state, pipeline, {name: reference take}) of a scene saved as the studio saves it."""
    pipe = Pipeline.load()
    scene = Scene(task="lift")
    specs = pipe.sample_variants(scene, 2, 7)
    vs = [sf.Variant(uid=f"uid{i}", name=f"Variant {i + 1}", colour="#3182bd", seed=s.seed,
                     latent=s.latent, final_obj_pose=s.final_obj_pose) for i, s in enumerate(specs)]
    vs.append(sf.Variant(uid="uid2", name="Dropped", colour="#31a354", seed=99, latent=specs[0].latent,
                         status="discarded"))
    timing = TimingCurve.preset("ease-in-out")
    # one variant at a time, as the studio's jobs may run them; the export batches them
    inters = [pipe.generate_variant(scene, v, name=v.name) for v in vs[:2]]
    for v, inter in zip(vs, inters):
        v.plan = inter.plan
    refs = {v.name: i.render(N, timing, FPS) for v, i in zip(vs, inters)}
    doc = sf.scene_file_dict(scene, vs, chosen="uid1", current="uid0", timing=timing, n_frames=N,
                             fps=FPS, sample_seed=7, body=pipe.body.model_id(),
                             fingerprints={v.uid: sf.take_fingerprint(refs[v.name]) for v in vs[:2]})
    path = tmp_path_factory.mktemp("scene") / "lift.toho.json"
    path.write_text(json.dumps(doc))
    return path, sf.read_document_file(path), pipe, refs


@pytest.fixture()
def shared_pipeline(made, monkeypatch):
    """Pipeline.load() returns the module's pipeline (saves loading the networks per test)."""
    monkeypatch.setattr(Pipeline, "load", classmethod(lambda cls, *a, **k: made[2]))


def _same_motion(a, b, atol=1e-4) -> None:
    """Same frames, joint rotations (as matrices: a file stores them normalised), root and object."""
    assert a.n_frames == b.n_frames and a.fps == pytest.approx(b.fps)
    rot = lambda t: rot6d_to_matrix(t.pose.double())
    torch.testing.assert_close(rot(a), rot(b), atol=atol, rtol=0)
    for k in ("transl", "obj_transl", "obj_rot"):
        torch.testing.assert_close(getattr(a, k).double(), getattr(b, k).double(), atol=atol, rtol=0)


def test_all_variants_to_one_glb_validates(made, tmp_path, gltf_validator, capsys):  # noqa: F811
    path, _, _, refs = made
    out = tmp_path / "all.glb"
    assert main(["export", str(path), "--variant", "all", "--out", str(out), "--json"]) == 0
    info = json.loads(capsys.readouterr().out)
    assert info["files"] == [str(out)] and info["warnings"] == []   # reproduced the saved motions
    assert info["takes"] == [{"name": n, "frames": N, "fps": FPS} for n in ("Variant 1", "Variant 2")]
    g = pygltflib.GLTF2().load(str(out))
    assert [a.name for a in g.animations] == ["Variant_1", "Variant_2"]   # not the discarded one
    (rep,) = gltf_validator([out])
    assert _errors(rep) == [] and rep["info"]["animationCount"] == 2


def test_named_variant_to_npz_matches_the_saved_take(made, tmp_path, shared_pipeline, recwarn):
    path, _, pipe, refs = made
    out = tmp_path / "one.npz"
    assert main(["export", str(path), "--variant", "Variant 1", "--out", str(out)]) == 0
    t = load_amass_npz(out, body=pipe.body)
    assert t.n_frames == N and t.fps == FPS and t.name == "Variant 1"
    _same_motion(t, refs["Variant 1"])
    assert not [w for w in recwarn if issubclass(w.category, SceneMismatchWarning)]


def test_which_variants(made):
    _, state, _, _ = made
    names = lambda vs: [v.name for v in vs]
    assert names(pick_variants(state, None)) == ["Variant 2"]                # the chosen one
    assert names(pick_variants({**state, "chosen": None}, None)) == ["Variant 1"]
    assert names(pick_variants(state, "all")) == ["Variant 1", "Variant 2"]
    assert names(pick_variants(state, "uid0")) == ["Variant 1"]
    assert names(pick_variants(state, "dropped")) == ["Dropped"]              # asked for by name
    assert scene_frames(N, FPS, None, 48.0) == (79, 48.0)                     # same duration
    assert scene_frames(N, FPS, 79, None) == (79, pytest.approx(48.0))
    assert scene_frames(N, FPS, 10, 12.0) == (10, 12.0)


def test_unknown_variant_names_the_ones_there_are(made, tmp_path, capsys):
    path = made[0]
    with pytest.raises(InputError, match=r"no variant 'Nope'.*'Variant 1', 'Variant 2', 'Dropped'"):
        load_takes(path, variant="Nope")
    assert main(["export", str(path), "--variant", "Nope", "--out", str(tmp_path / "x.glb")]) == 2
    assert "'Variant 2'" in capsys.readouterr().err and not (tmp_path / "x.glb").exists()


@pytest.mark.parametrize("edit,needle", [
    (lambda text, d: text[: len(text) // 2], "not valid JSON"),
    (lambda text, d: json.dumps({**d, "version": sf.FILE_VERSION + 1}), "newer TOHO Studio"),
    (lambda text, d: json.dumps({**d, "variants": [{"uid": "x"}]}), "damaged"),
    (lambda text, d: json.dumps({**d, "variants": []}), "sample variants in the studio"),
])
def test_bad_scene_files_are_refused(made, tmp_path, edit, needle):
    text = made[0].read_text()
    bad = tmp_path / "bad.toho.json"
    bad.write_text(edit(text, json.loads(text)))
    with pytest.raises(InputError, match=needle):
        load_takes(bad)


def test_other_weights_warn_and_frames_override(made, tmp_path, shared_pipeline):
    path, _, _, refs = made
    d = json.loads(path.read_text())
    d["fingerprints"]["uid1"]["pose_mean"] += 0.01             # "made by other weights"
    other = tmp_path / "other.toho.json"
    other.write_text(json.dumps(d))
    with pytest.warns(SceneMismatchWarning, match="Variant 2.*differs from the saved one"):
        (t,) = load_takes(other, fps=48.0)                     # the chosen variant, re-rendered
    assert t.n_frames == 79 and t.fps == 48.0
    half = dataclasses.replace(t, fps=FPS, pose=t.pose[::2], transl=t.transl[::2],
                               obj_transl=t.obj_transl[::2], obj_rot=t.obj_rot[::2])
    _same_motion(half, refs["Variant 2"])        # rendered, not resampled: every other frame is exact


@pytest.mark.parametrize("ext,files", [("fbx", ["g.fbx"]), ("bvh", ["g_variant_1.bvh", "g_variant_2.bvh"]),
                                       ("npz", ["g_variant_1.npz", "g_variant_2.npz"])])
def test_generate_writes_every_format(tmp_path, shared_pipeline, ext, files, capsys):
    assert main(["generate", "--task", "lift", "--variants", "2", "--frames", "8",
                 "--out", str(tmp_path / f"g.{ext}")]) == 0
    assert sorted(p.name for p in tmp_path.iterdir()) == files


def test_scene_frames_follow_the_resample_rules():
    """--fps alone: frames at k / fps up to the end, for a scene as for a motion .npz."""
    from toho_core.export.resample import target_frames
    assert target_frames(40, 24.0, None, 31.2) == (51, 31.2)        # 1.625 s * 31.2 = 50.7 -> 51
    assert scene_frames(40, 24.0, None, 31.2) == (51, 31.2)
    assert scene_frames(40, 24.0, None, 1.0) == (2, 1.0)             # never fewer than 2 frames
    with pytest.raises(InputError, match="between 1 and 240"):       # limits.FPS_RANGE
        scene_frames(40, 24.0, None, 0.1)
