"""Generated motions stay the same bits through refactors (issue #17).

The reference ``tests/data/bit_identity_ref.npz`` was made by this file's ``__main__``, first from
the code before the #17 tidy, on 2026-12-18 for issue #14 (a deliberate change of the motion:
the chained approach, the table in the refinement, the new weights and gait bank), and last the same
day for issue #15 (deliberate: the goal net's latent sampled at ``limits.GRASP_TEMPERATURE`` = 0.5
instead of 0, with redraws of grasps the refinement cannot make valid; then planted feet that
pivot about the heel instead of twisting the ankle, footplant.PIVOT_DEG, and legs solved with a
soft reach near straight, footplant.SOFT_IK), and last for issue #14 (deliberate: planted swings
of 0.8 of a step that move forward once the foot is up, steps scaled with the root's speed, full
lifts on the INR's own footfalls, heel-off re-solved until the ankle is in range, short approaches
as long as their walker takes), and last for issues #14 and #18 (deliberate: weights and gait bank
retrained on the corpus that walks like a person, joins between chained windows eased to a
continuous velocity, the two-window walk's last key chosen in step, the put-down keeping the
carried fingers, the planted swing's forward motion over 0.8 of the swing, a lift profile with
bounded acceleration, the pelvis drop eased in seconds), and last for issue #15 (deliberate: the final grasp keyframe
carries the first where an arm within its ranges can, solved with a swivel and trunk search, and
the held fingers follow the keys: the object no longer slides in the hand), and last on
2026-12-24 for issues #15 and #14 (deliberate: the scene frame faces the table edge the person
reaches across, weights retrained on a corpus that leans before it squats and keeps swing feet in
the ankle's range, an approach's planted feet ending on its keyframe's feet, the grasping hand
kept on or above the table top in the refinement, the default grasp temperature 0.5 -> 0.75), and
last for issues #15 and #14 (deliberate: the final keyframe stands on the first one's feet, a
sampled final object pose moving with the body; the free left hand in the refinement's table loss
and moved back out of the top's edge by the table clean-up; the walk's keys grounded on this body's
soles, the INR's own footfalls laid flat on the floor, toes bent up over the floor; the hips kept
back out of the top's edge over the planted feet; toes re-posed only where under the floor), and
last on 2026-12-25 for issue #15 (deliberate: weights and gait bank retrained on the corpus whose
offhand hands the object to the left hand; offhand takes hand over: motion/handover.py), and
last the same day for issue #15 with report numbers added only (the hand in the face, the drink's
facing; the motions and every earlier number unchanged), and last the same day for issue #15
(deliberate: task targets, optim/task_target.py; the default drink's final keyframe had the hand
in the face and now holds the mug out of it), and last the same day for issue #15 (deliberate:
the hand kept out of the object on its way into the grasp, motion/way_in.py, which moves the pass
case's hand; with it off the motions were bit-identical and only the report's new way-in numbers
were added): the default
scene (``Scene()``, the studio's "new scene": mug on the
table, human 2 m away) with the bundled body and weights, four tasks, one variant each at a fixed
seed, rendered at two frame counts and timings. It holds the saved plan (grasp keyframes, goal-net
latents, final object pose), the rendered takes (pose, root translation, object pose, hand contact)
and every number of ``Interaction.metrics`` and of the quality suite's report. A refactor that
moves code must reproduce all of them; atol 1e-5 only absorbs another CPU family's last bits (on
the machine that made it the difference is exactly 0).

Regenerate (only when a change of the motion is intended and said so):
``.venv/bin/python tests/test_bit_identity.py``.
"""

from __future__ import annotations

import os
from pathlib import Path

import numpy as np
import pytest

REF = Path(__file__).parent / "data" / "bit_identity_ref.npz"
CASES = (("drink", 3), ("pour", 11), ("pass", 7), ("offhand", 5))   # (task, seed): one variant each
RENDERS = ((32, "uniform"), (12, "ease-in-out"))    # (frames, timing preset)
ATOL = 1e-5


def _numbers(d, prefix: str, out: dict[str, float]) -> None:
    """The numeric leaves of a report dict, keyed by path; timings (``seconds``, ``*_s``) left out."""
    if isinstance(d, dict):
        for k, v in d.items():
            if k == "seconds" or str(k).endswith("_s"):
                continue
            _numbers(v, f"{prefix}/{k}", out)
    elif isinstance(d, (list, tuple)):
        for i, v in enumerate(d):
            _numbers(v, f"{prefix}/{i}", out)
    elif isinstance(d, (bool, int, float)) and not isinstance(d, str):
        out[prefix] = float(d)


def generate() -> dict[str, np.ndarray]:
    """Every array the reference holds, from the current code."""
    import torch

    from toho_core.motion.timing import TimingCurve
    from toho_core.pipeline import Pipeline
    from toho_core.quality import QualityConfig, evaluate_scene
    from toho_core.scene import Scene

    torch.set_num_threads(min(2, os.cpu_count() or 1))
    pipe = Pipeline.load()
    arrays: dict[str, np.ndarray] = {}
    numbers: dict[str, float] = {}
    for task, seed in CASES:
        scene = Scene(task=task)
        inter = pipe.generate(scene, 1, seed=seed)[0]
        plan = inter.plan
        arrays[f"{task}/plan/grasp_pose"] = plan.grasp_pose.numpy()        # (2, 55, 6)
        arrays[f"{task}/plan/grasp_transl"] = plan.grasp_transl.numpy()    # (2, 3)
        arrays[f"{task}/plan/goal_z"] = plan.goal_z.numpy()                # (2, L)
        arrays[f"{task}/plan/final_obj_pose"] = np.asarray(plan.final_obj_pose)  # (6,)
        arrays[f"{task}/plan/durations"] = np.asarray(plan.durations)     # (2,)
        takes = []
        for n, timing in RENDERS:
            take = inter.render(n, TimingCurve.preset(timing))
            key = f"{task}/{n}"
            arrays[f"{key}/pose"] = take.pose.numpy()                  # (n, 55, 6)
            arrays[f"{key}/transl"] = take.transl.numpy()              # (n, 3)
            arrays[f"{key}/obj_rot"] = take.obj_rot.numpy()            # (n, 3, 3)
            arrays[f"{key}/obj_transl"] = take.obj_transl.numpy()      # (n, 3)
            arrays[f"{key}/contact"] = take.contact.numpy()            # (n,) bool
            arrays[f"{key}/penetration"] = take.penetration.numpy()    # (n,)
            _numbers(inter.metrics(take), f"{key}/metrics", numbers)
            takes.append(take)
        qs = evaluate_scene(takes[:1], pipe.body, scene, config=QualityConfig(per_frame=False))
        _numbers(qs["takes"][0], f"{task}/quality", numbers)
    arrays["numbers/keys"] = np.array(sorted(numbers))
    arrays["numbers/values"] = np.array([numbers[k] for k in sorted(numbers)], dtype=np.float64)
    return arrays


@pytest.fixture(scope="module")
def now() -> dict[str, np.ndarray]:
    return generate()


@pytest.fixture(scope="module")
def ref() -> dict[str, np.ndarray]:
    with np.load(REF, allow_pickle=False) as z:
        return {k: z[k] for k in z.files}


def test_reference_is_small_and_complete(ref):
    """The committed reference covers four tasks (a handover among them), both renders and the report numbers."""
    assert REF.stat().st_size < 300_000
    for task, _ in CASES:
        for n, _ in RENDERS:
            assert ref[f"{task}/{n}/pose"].shape == (n, 55, 6)
    assert len(ref["numbers/keys"]) == len(ref["numbers/values"]) > 100


def test_motions_are_bit_identical(now, ref):
    """Plans, takes and contact flags match the reference (exactly, on the reference machine)."""
    assert sorted(now) == sorted(ref)
    worst = {}
    for k, want in ref.items():
        if k.startswith("numbers/"):
            continue
        got = now[k]
        assert got.shape == want.shape and got.dtype == want.dtype, k
        if want.dtype == bool:
            assert np.array_equal(got, want), k
        else:
            worst[k] = float(np.abs(got.astype(np.float64) - want).max())
    bad = {k: v for k, v in worst.items() if v > ATOL}
    assert not bad, f"motions differ from the reference: {bad}"


def test_metric_numbers_are_unchanged(now, ref):
    """Interaction.metrics and the quality suite give the reference's numbers for each take."""
    assert list(now["numbers/keys"]) == list(ref["numbers/keys"])
    diff = np.abs(now["numbers/values"] - ref["numbers/values"])
    scale = np.maximum(1.0, np.abs(ref["numbers/values"]))
    bad = [(k, float(a), float(b)) for k, a, b, d, s in
           zip(ref["numbers/keys"], now["numbers/values"], ref["numbers/values"], diff, scale)
           if d > ATOL * s]
    assert not bad, f"report numbers differ from the reference: {bad[:10]}"


if __name__ == "__main__":
    os.environ.setdefault("XDG_CACHE_HOME", str(Path(__file__).resolve().parents[1] / ".cache"))
    data = generate()
    REF.parent.mkdir(parents=True, exist_ok=True)
    tmp = REF.with_suffix(".tmp.npz")
    np.savez_compressed(tmp, **data)
    os.replace(tmp, REF)
    print(f"wrote {REF} ({REF.stat().st_size} bytes, {len(data)} arrays, "
          f"{len(data['numbers/keys'])} report numbers)")
