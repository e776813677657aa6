"""The document's parts on their own: the plain-Python events and undo stack (merging as
QUndoStack did), the model importing and running without Qt, the typed generation messages and
errors (they keep their type across the process boundary), and the pipeline protocol that the
real pipeline and the test fake both implement."""

from __future__ import annotations

import inspect
import pickle
import subprocess
import sys
import textwrap
from pathlib import Path

import pytest

from app.model.events import Event, EventGroup
from app.model.undo import Command, UndoStack
from toho_core.errors import (
    BodyLoadError,
    Cancelled,
    InputError,
    TohoError,
    UnsafeFileError,
    WorkerError,
    error_from_kind,
    error_kind,
    error_parts,
    user_message,
)

ROOT = Path(__file__).resolve().parents[1]


# ---------------------------------------------------------------- events
def test_events_call_their_callbacks_in_order_and_disconnect():
    class Things(EventGroup):
        moved: Event
        named: Event
    ev = Things()
    assert sorted(ev.names()) == ["moved", "named"]
    got = []
    first = ev.moved.connect(lambda x: got.append(("a", x)))
    ev.moved.connect(lambda x: got.append(("b", x)))
    ev.moved.emit(3)
    ev.moved.disconnect(first)
    ev.moved.disconnect(first)          # twice: ignored
    ev.moved.emit(4)
    ev.named.emit("x")                  # nobody listens
    assert got == [("a", 3), ("b", 3), ("b", 4)]
    assert Things().moved is not ev.moved   # one Event per instance


# ---------------------------------------------------------------- undo stack
class SetValue(Command):
    """Sets box["v"]; commands of one drag (same token) merge."""

    def __init__(self, box: dict, value: int, token: int | None = None) -> None:
        super().__init__(f"set {value}")
        self.box, self.before, self.after, self.token = box, box["v"], value, token

    def id(self) -> int:
        return 1 if self.token is not None else -1

    def merge_with(self, other: Command) -> bool:
        if not isinstance(other, SetValue) or other.token != self.token:
            return False
        self.after = other.after
        self.obsolete = self.after == self.before
        return True

    def redo(self) -> None:
        self.box["v"] = self.after

    def undo(self) -> None:
        self.box["v"] = self.before


def _stack():
    st = UndoStack()
    log: dict[str, list] = {k: [] for k in ("index", "clean", "can_undo", "undo_text")}
    for k, lst in log.items():
        getattr(st.events, k).connect(lst.append)
    return st, log


def test_push_undo_redo_and_the_redo_history():
    st, log = _stack()
    box = {"v": 0}
    for v in (1, 2, 3):
        st.push(SetValue(box, v))
    assert box["v"] == 3 and st.count() == 3 and st.index() == 3 and st.undo_text() == "set 3"
    st.undo()
    st.undo()
    assert box["v"] == 1 and st.can_redo() and st.redo_text() == "set 2"
    st.push(SetValue(box, 9))                 # drops the redo history
    assert st.count() == 2 and not st.can_redo() and box["v"] == 9
    st.undo()
    st.undo()
    st.undo()                                 # nothing left: ignored
    assert box["v"] == 0 and st.index() == 0 and not st.can_undo()
    assert log["index"] == [1, 2, 3, 2, 1, 2, 1, 0] and log["can_undo"][-1] is False


def test_a_drag_merges_into_one_step_and_a_drag_back_leaves_none():
    st, log = _stack()
    box = {"v": 0}
    for v in (1, 2, 3):
        st.push(SetValue(box, v, token=7))
    assert st.count() == 1 and box["v"] == 3
    assert log["index"] == [1, 1, 1]          # a merge tells listeners too (autosave follows drags)
    st.push(SetValue(box, 4, token=8))        # another drag: another step
    assert st.count() == 2
    for v in (5, 3):                          # ... that ends where it began
        st.push(SetValue(box, v, token=8))
    assert st.count() == 1 and st.index() == 1 and box["v"] == 3
    st.undo()
    assert box["v"] == 0


def test_clean_state_and_merging_past_it():
    st, log = _stack()
    box = {"v": 0}
    assert st.is_clean()
    st.push(SetValue(box, 1, token=1))
    assert not st.is_clean() and log["clean"] == [False]
    st.set_clean()                            # saved mid-drag
    st.push(SetValue(box, 2, token=1))        # does not merge into the saved state
    assert st.count() == 2 and not st.is_clean()
    st.undo()
    assert st.is_clean() and log["clean"] == [False, True, False, True]
    st.reset_clean()
    assert not st.is_clean() and log["clean"][-1] is False
    st.clear()
    assert st.count() == 0 and st.is_clean() and log["clean"][-1] is True and log["index"][-1] == 0


def test_the_clean_state_goes_with_its_dropped_redo_history():
    st, _ = _stack()
    box = {"v": 0}
    st.push(SetValue(box, 1))
    st.set_clean()
    st.undo()
    st.push(SetValue(box, 5))                 # the saved state (v=1) cannot come back
    st.undo()
    assert not st.is_clean()
    st.redo()
    assert not st.is_clean()


def test_the_oldest_steps_go_past_the_limit():
    st = UndoStack(limit=3)
    box = {"v": 0}
    st.set_clean()
    for v in range(1, 6):
        st.push(SetValue(box, v))
    assert st.count() == 3 and st.index() == 3 and [st.text(i) for i in range(3)] == ["set 3", "set 4", "set 5"]
    for _ in range(5):
        st.undo()
    assert box["v"] == 2 and not st.is_clean()   # the saved state fell off the bottom


# ---------------------------------------------------------------- no Qt in the model
NO_QT = textwrap.dedent("""
    import sys
    from app.model import DocumentModel, files
    from app.model.frames import FrameSource
    from app import messages, pipeline_api
    from toho_core.body import BodyModel, make_fixture_body
    from toho_core.variant import Variant
    sys.path.insert(0, "tests")
    from test_app_fakes import FakeInteraction
    doc = DocumentModel()
    doc.set_body(BodyModel(make_fixture_body()))
    doc.set_task("pour")
    doc.move_object_on_surface(0.1, 0.05)
    (uid,) = doc.add_variants([Variant(seed=1, latent=[0.1] * 16, final_obj_pose=[0.1, 1.1, -0.2, 0, 0, 0])])
    doc.store_motion(uid, doc.motion_key(doc.variant(uid)), FakeInteraction(doc.scene, doc.variant(uid), doc.body))
    doc.apply_preset("ease-in-out")
    assert doc.take(uid) is not None and doc.metrics(uid, wait=True) is not None
    FrameSource(doc.take(uid), doc.body).frame(3)
    doc.play(); doc.playback.advance(100); doc.pause()
    doc.undo_stack.undo(); doc.undo_stack.redo()
    files.save_document(doc, sys.argv[1])
    files.open_document(DocumentModel(), sys.argv[1])
    qt = sorted(m for m in sys.modules if m.split(".")[0] in ("PySide6", "shiboken6", "pyvista", "pyvistaqt", "vtk"))
    print("QT:", qt)
""")


def test_the_model_imports_and_runs_without_qt(tmp_path):
    out = subprocess.run([sys.executable, "-c", NO_QT, str(tmp_path / "s.toho.json")], cwd=ROOT,
                         capture_output=True, text=True, timeout=300)
    assert out.returncode == 0, out.stderr[-3000:]
    assert out.stdout.strip().splitlines()[-1] == "QT: []"


def test_app_model_never_imports_qt_in_its_source():
    """Static backstop for the subprocess test: no module of app/model names Qt or pyvista."""
    bad = [p.name for p in (ROOT / "app" / "model").glob("*.py")
           if any(w in p.read_text() for w in ("import PySide6", "from PySide6", "pyvista"))]
    assert bad == []


# ---------------------------------------------------------------- typed errors and messages
@pytest.mark.parametrize("exc,kind", [
    (Cancelled("generation cancelled"), "cancelled"),
    (BodyLoadError("SMPL-X directory '/x' does not exist"), "body"),
    (UnsafeFileError("pickled"), "unsafe-file"),
    (InputError("bad task"), "input"),
    (TohoError("core"), "toho"),
    (RuntimeError("boom"), "other"),
])
def test_errors_keep_their_type_across_a_boundary(exc, kind):
    assert error_kind(exc) == kind
    k, msg = error_parts(exc)
    back = error_from_kind(*pickle.loads(pickle.dumps((k, msg))))
    assert type(back) is (type(exc) if kind != "other" else WorkerError)
    assert user_message(back) == user_message(exc)


def test_messages_are_typed_and_pickle_with_their_error():
    from app.messages import Done, Failed, Fatal, GenerateRequest, Progress, Ready
    f = pickle.loads(pickle.dumps(Failed.of(3, Cancelled("generation cancelled"))))
    assert isinstance(f.error(), Cancelled) and f.job == 3
    f = pickle.loads(pickle.dumps(Failed.of(4, BodyLoadError("no SMPLX_NEUTRAL.npz"))))
    assert isinstance(f.error(), BodyLoadError) and "SMPLX_NEUTRAL" in str(f.error())
    assert isinstance(Fatal.of(InputError("x")).error(), InputError)
    p = pickle.loads(pickle.dumps(Progress(2, 0.5, "grasp")))
    assert (p.job, p.fraction, p.stage) == (2, 0.5, "grasp")
    assert pickle.loads(pickle.dumps(GenerateRequest(1, {"task": "pour"}, [{}]))).scene == {"task": "pour"}
    assert Done(1, []).results == []
    r = pickle.loads(pickle.dumps(Ready(1234)))
    assert r.pid == 1234 and r.kind == "ready"
    with pytest.raises(TypeError):            # no tuple view: fields are read by name
        r[0]


# ---------------------------------------------------------------- the pipeline protocol
def _params(fn) -> list[str]:
    return [p for p in inspect.signature(fn).parameters if p != "self"]


@pytest.mark.parametrize("proto_name", ["GenerationPipeline", "Motion"])
def test_the_pipeline_and_the_fake_implement_the_protocols(fixture_body, proto_name):
    from test_app_fakes import FakeInteraction, FakePipeline, tiny_real_pipeline

    from app import pipeline_api
    from toho_core.scene import Scene
    proto = getattr(pipeline_api, proto_name)
    real_pipe, fake_pipe = tiny_real_pipeline(fixture_body), FakePipeline(fixture_body)
    scene = Scene()
    if proto_name == "GenerationPipeline":
        impls = [real_pipe, fake_pipe]
    else:
        spec = fake_pipe.sample_variants(scene, 1, 0)[0]
        impls = [real_pipe.generate_variants(scene, [spec])[0], FakeInteraction(scene, spec, fixture_body)]
    methods = [n for n, v in vars(proto).items() if inspect.isfunction(v) and not n.startswith("_")]
    assert methods
    for impl in impls:
        assert isinstance(impl, proto), type(impl)
        for name in methods:   # every parameter the studio passes, by the same name
            assert set(_params(getattr(proto, name))) <= set(_params(getattr(impl, name))), (type(impl), name)


def test_the_fake_decodes_like_it_samples(fixture_body):
    from test_app_fakes import FakePipeline

    from toho_core.scene import Scene
    pipe = FakePipeline(fixture_body)
    specs = pipe.sample_variants(Scene(), 2, 5)
    assert pipe.decode_variants(Scene(), [s.latent for s in specs]) == [s.final_obj_pose for s in specs]
