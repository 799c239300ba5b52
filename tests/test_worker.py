"""The add-on's one worker (addon/stokes_cage/worker.py), driven without Blender: a stand-in operator, window
manager and events take it through the modal path (timer, progress, Esc, the panel's Cancel) and the
blocking one, with the real native work (a bind that reports progress and honours cancel)."""
import contextlib
import importlib.util
import threading
import time
from pathlib import Path
from types import SimpleNamespace

import numpy as np

import stokes_cage as sc
from test_native_bind import cube

_spec = importlib.util.spec_from_file_location(
    "stokes_cage_worker", Path(__file__).resolve().parents[1] / "addon" / "stokes_cage" / "worker.py")
worker = importlib.util.module_from_spec(_spec)
_spec.loader.exec_module(worker)
worker._core = lambda: sc   # in Blender, the add-on's core module; here the wheel it forwards to


class WindowManager:
    def __init__(self):
        self.progress, self.calls, self.stokes_cage_progress = [], [], 0.0

    def event_timer_add(self, step, window=None):
        self.calls.append("timer_add")
        return "timer"

    def event_timer_remove(self, timer):
        self.calls.append("timer_remove")

    def modal_handler_add(self, op):
        self.calls.append("modal")

    def progress_begin(self, lo, hi):
        self.calls.append("begin")

    def progress_update(self, value):
        self.progress.append(value)

    def progress_end(self):
        self.calls.append("end")


class Workspace:
    def __init__(self):
        self.texts = []

    def status_text_set(self, text):
        self.texts.append(text)


def context():
    return SimpleNamespace(window_manager=WindowManager(), window=None, screen=None, workspace=Workspace())


class Bind(worker.Worker):
    """A stand-in operator: binds the cube at a resolution slow enough to cancel part-way."""

    bl_label = "Bind"

    def __init__(self, resolution=48, problem=None):
        self.resolution, self.problem, self.reports, self.applied = resolution, problem, [], 0

    def report(self, kind, message):
        self.reports.append((next(iter(kind)), message))

    def object_mode(self, context):
        return contextlib.nullcontext()  # no objects, no modes: Blender's side is tests/blender/test_scripting.py

    def prepare(self, context):
        self.v, self.f = cube()
        return self.problem

    def work(self, progress):
        self.result = sc.bind(self.v, self.f, [[0.5, 0.5, 0.5], [0.2, 0.3, 0.4]], resolution=self.resolution,
                              progress=progress)

    def apply(self, context):
        self.applied += 1
        return {"FINISHED"}


def run_modal(op, ctx, esc_after=None, cancel_after=None, timeout=60.0):
    assert op.invoke(ctx, None) == {"RUNNING_MODAL"}
    t0, result = time.time(), {"RUNNING_MODAL"}
    while result == {"RUNNING_MODAL"} and time.time() - t0 < timeout:
        time.sleep(0.02)
        kind = "TIMER"
        if esc_after is not None and op._fraction >= esc_after:
            kind = "ESC"
        if cancel_after is not None and op._fraction >= cancel_after:
            worker.request_cancel()
        result = op.modal(ctx, SimpleNamespace(type=kind))
        if kind == "ESC":  # the next timer event sees the cancelled thread end
            result = op.modal(ctx, SimpleNamespace(type="TIMER"))
    return result


def test_modal_run_applies_once_with_progress_and_cleans_up():
    op, ctx = Bind(resolution=24), context()
    assert run_modal(op, ctx) == {"FINISHED"} and op.applied == 1
    np.testing.assert_allclose(op.result.weights.sum(1), 1.0, atol=1e-9)
    wm = ctx.window_manager
    assert wm.calls[:3] == ["timer_add", "modal", "begin"] and wm.calls[-2:] == ["timer_remove", "end"]
    assert wm.stokes_cage_progress == 0.0 and ctx.workspace.texts[-1] is None
    assert all("(Esc to cancel)" in t for t in ctx.workspace.texts[:-1])


def test_escape_and_the_panel_cancel_write_nothing():
    for kwargs in (dict(esc_after=0.2), dict(cancel_after=0.2)):
        op, ctx = Bind(), context()
        assert run_modal(op, ctx, **kwargs) == {"CANCELLED"}
        assert op.applied == 0 and op.reports == [("WARNING", "Bind cancelled; nothing was changed")]
        assert ctx.window_manager.calls[-2:] == ["timer_remove", "end"]


def test_a_problem_stops_before_any_thread_and_errors_are_reported():
    op, ctx = Bind(problem="the cage has no faces"), context()
    assert op.invoke(ctx, None) == {"CANCELLED"} and op.reports == [("ERROR", "the cage has no faces")]
    assert ctx.window_manager.calls == [] and op.applied == 0
    op = Bind()
    op.work = lambda progress: sc.bind(op.v, op.f[1:], [[0.5, 0.5, 0.5]])
    assert op.execute(context()) == {"CANCELLED"} and op.applied == 0
    assert op.reports[0][0] == "ERROR" and "not closed" in op.reports[0][1]


def test_blocking_run_keeps_the_main_thread_updating_progress():
    op, ctx = Bind(resolution=32), context()
    main = threading.get_ident()
    seen = []
    inner = op.work

    def work(progress):
        seen.append(threading.get_ident())
        inner(progress)

    op.work = work
    assert op.execute(ctx) == {"FINISHED"} and op.applied == 1
    assert seen and seen[0] != main                      # the work ran in the worker thread
    assert ctx.window_manager.calls == ["begin", "end"] and ctx.window_manager.progress[-1] == 100


class BindAfterReading(Bind):
    """A stand-in whose main-thread phase reads 20 "frames" (as the bake does) before the bind."""

    def __init__(self, **kwargs):
        super().__init__(**kwargs)
        self.read_frames, self.restored, self.worked = [], False, False

    def read(self, context):
        def frames():
            try:
                for f in range(20):
                    time.sleep(0.01)
                    self.read_frames.append(f)
                    yield (f + 1) / 20
            finally:
                self.restored = True      # the bake puts the scene's frame back here
        return frames()

    def work(self, progress):
        self.worked = True
        super().work(progress)


def test_a_main_thread_reading_phase_runs_first_and_escape_during_it_cancels_cleanly():
    op, ctx = BindAfterReading(resolution=16), context()
    assert run_modal(op, ctx) == {"FINISHED"} and op.applied == 1
    assert op.read_frames == list(range(20)) and op.restored and op.worked
    # The bar: the reading fills its first half, the work the rest.
    progress = ctx.window_manager.progress
    assert progress == sorted(progress) and any(0 < p <= 50 for p in progress)
    op, ctx = BindAfterReading(), context()
    assert run_modal(op, ctx, esc_after=0.1) == {"CANCELLED"}
    assert 0 < len(op.read_frames) < 20 and op.restored and not op.worked and op.applied == 0
    assert op.reports == [("WARNING", "Bind cancelled; nothing was changed")]
    assert ctx.window_manager.calls[-2:] == ["timer_remove", "end"]
    # From a script the reading runs to the end, then the work; a failure while reading is reported.
    op = BindAfterReading(resolution=16)
    assert op.execute(context()) == {"FINISHED"} and op.read_frames == list(range(20)) and op.applied == 1
    op = BindAfterReading()

    def failing(context):
        yield 0.5
        raise ValueError("frame 2 has 7 vertices, the template 8")
    op.read = failing
    assert op.execute(context()) == {"CANCELLED"} and not op.worked
    assert op.reports == [("ERROR", "frame 2 has 7 vertices, the template 8")]


def test_after_an_options_dialog_the_work_runs_modal():
    op, ctx = Bind(resolution=16), context()
    ctx.window_manager.invoke_props_dialog = lambda operator: {"RUNNING_MODAL"}
    assert op.invoke_dialog(ctx) == {"RUNNING_MODAL"}
    assert op.execute(ctx) == {"RUNNING_MODAL"}            # the dialog's OK: modal, so Esc can cancel it
    assert ctx.window_manager.calls[:2] == ["timer_add", "modal"]
    result = {"RUNNING_MODAL"}
    while result == {"RUNNING_MODAL"}:
        time.sleep(0.02)
        result = op.modal(ctx, SimpleNamespace(type="TIMER"))
    assert result == {"FINISHED"} and op.applied == 1
    assert op.execute(context()) == {"FINISHED"}            # a script's call afterwards blocks, as before
