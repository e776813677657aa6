"""The fuzz suite: every case of ``fuzz_cases.cases()`` ends in one clear error (the right
class, a message naming the file or field and what was expected, no advice that weakens safety)
or, for awkward inputs that must work, in a correct result; none leaves a file behind."""

from __future__ import annotations

import pytest
from fuzz_cases import cases, run_case
from hypothesis import given, settings
from hypothesis import strategies as st

from toho_core.errors import InputError
from toho_core.scene import Scene
from toho_core.scenefile import parse_document_dict, scene_file_dict
from toho_core.variant import Variant

CASES = cases()


@pytest.mark.parametrize("case", CASES, ids=[f"{c.surface}: {c.name}" for c in CASES])
def test_fuzz_case(case, tmp_path):
    r = run_case(case, tmp_path)
    assert r.outcome == ("accepted" if case.expect is None else "clear"), r.message
    assert not r.files_left, f"files left behind: {r.files_left}"
    assert r.seconds < 20, f"{r.seconds:.1f} s"


# ------------------------------------------------------------------ any value in any field
FIELDS = ["version", "scene", "scene.task", "scene.version", "scene.object", "scene.object.source",
          "scene.object.seed", "scene.object.position", "scene.object.rotation",
          "scene.object.pinned_final", "scene.object.units", "scene.table", "scene.table.enabled",
          "scene.table.centre", "scene.table.size", "scene.table.height", "scene.human",
          "scene.human.betas", "scene.human.position", "scene.human.heading", "scene.human.gender",
          "variants", "variants.0", "variants.0.seed", "variants.0.latent", "variants.0.name",
          "variants.0.final_obj_pose", "variants.0.status", "variants.0.plan", "variants.0.uid",
          "chosen", "current", "timing", "timing.points", "timing.end_slopes", "timing.interp",
          "n_frames", "fps", "sample_seed", "body", "fingerprints", "recovery"]
JSON = st.recursive(
    st.none() | st.booleans() | st.integers(-2 ** 70, 2 ** 70) | st.floats() | st.text(max_size=12),
    lambda inner: st.lists(inner, max_size=6) | st.dictionaries(st.text(max_size=8), inner, max_size=4),
    max_leaves=16)


@settings(max_examples=400, deadline=None)
@given(field=st.sampled_from(FIELDS), value=JSON)
def test_any_value_in_any_scene_file_field_is_read_or_refused_clearly(field, value):
    d = scene_file_dict(Scene(task="lift"), [Variant(seed=3, latent=[0.1] * 16, name="v")])
    cur, keys = d, field.split(".")
    for k in keys[:-1]:
        cur = cur[int(k)] if isinstance(cur, list) else cur[k]
    last = keys[-1]
    if isinstance(cur, list):
        cur[int(last)] = value
    else:
        cur[last] = value
    try:
        state = parse_document_dict(d)
    except InputError as e:
        assert str(e) and "Traceback" not in str(e)
        return
    Scene.from_dict(state["scene"]).validate()        # what was read is a valid scene
