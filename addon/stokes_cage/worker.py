"""The one way long work runs: a mixin for operators whose work goes to a thread (the native core releases
the GIL) while Blender stays responsive.

An operator using it defines
- ``prepare(context)``: reads the scene on the main thread; returns a sentence if it cannot run, else None;
- ``work(progress)``: the computation, in the worker thread, touching no bpy data; ``progress(fraction)``
  returns False once the user cancelled, and the native calls then raise ``Cancelled``;
- ``apply(context)``: writes the result on the main thread and returns the operator's result set;
and may override ``read(context)`` (main-thread reading too long to do at once, such as the scene frame by
frame: a generator yielding the fraction read, run between prepare and work with Esc checked between
steps), ``status()`` (the status-bar text) and ``report_failure(error)``.

Invoked from the UI it runs modal: a timer polls the thread, the progress shows in the status bar, the
cursor and the panel, and Esc or the panel's Cancel (``request_cancel``) stops it; an operator that asks
for its options first (``invoke_dialog``) runs modal the same way once the dialog is confirmed. Run from a
script (``execute``), the same work runs in the thread while the main thread shows its progress.
Either way ``apply`` runs only when ``work`` finished: a cancelled or failed run writes nothing.

Scripts call it as Blender documents, with the objects named in ``context.temp_override(...)``: every read
and write goes through the context it is given, never the view layer's selection, and ``prepare`` and
``apply`` run in Object Mode (scene_io.object_mode), whatever mode each object was in, which is restored.
"""
import threading
import time

_cancel_requested = False


def request_cancel() -> None:
    """Asks the running work to stop (the panel's Cancel button)."""
    global _cancel_requested
    _cancel_requested = True


def _core():
    # Imported when first needed, not at the top: the tests load this file on its own, without its package,
    # and give it the wheel in place of core (tests/test_worker.py).
    from . import core
    return core


class Worker:
    verb = "working"
    _fraction = 0.0

    # -- to override ---------------------------------------------------------------------------------------
    def prepare(self, context):
        return None

    def read(self, context):
        return None

    def work(self, progress):
        raise NotImplementedError

    def apply(self, context):
        return {"FINISHED"}

    def status(self) -> str:
        return f"Stokes Cage: {self.verb} {100 * self._fraction:.0f}% (Esc to cancel)"

    def report_failure(self, error) -> None:
        self.report({"ERROR"}, str(error))

    def object_mode(self, context):
        """The guard around ``prepare`` and ``apply``: Object Mode, then each object's mode as it was."""
        from . import scene_io  # imported here: the machinery below runs without Blender in tests/test_worker.py
        return scene_io.object_mode(context)

    # -- the machinery -------------------------------------------------------------------------------------
    # With a reader, the first READ_SHARE of the progress bar is the reading, the rest the work.
    READ_SHARE = 0.5

    def _progress(self, fraction) -> bool:
        self._fraction = self._share + (1.0 - self._share) * fraction
        return not (self._cancel or _cancel_requested)

    def _run(self):
        try:
            self.work(self._progress)
        except Exception as e:  # reported on the main thread
            self._error = e

    def _start(self, context):
        global _cancel_requested
        _cancel_requested = False
        self._error, self._cancel, self._fraction, self._thread = None, False, 0.0, None
        with self.object_mode(context):
            problem = self.prepare(context)
        if problem:
            self.report({"ERROR"}, problem)
            return False
        self._reader = self.read(context)
        self._share = self.READ_SHARE if self._reader is not None else 0.0
        if self._reader is None:
            self._launch()
        return True

    def _launch(self):
        self._reader = None
        self._thread = threading.Thread(target=self._run, daemon=True)
        self._thread.start()

    def _read_some(self, context, seconds):
        """Advances the reader for about `seconds` (at least one step); launches the work when it is done.
        A failure while reading ends the run as a failure of the work would."""
        t0 = time.monotonic()
        try:
            with self.object_mode(context):
                for fraction in self._reader:
                    self._fraction = self._share * fraction
                    if time.monotonic() - t0 >= seconds:
                        return
        except Exception as e:
            self._reader, self._error = None, e
            return
        self._launch()

    def _busy(self) -> bool:
        return self._reader is not None or (self._thread is not None and self._thread.is_alive())

    def _cancel_reading(self) -> bool:
        """Closes the reader if the user cancelled while it ran (its finally blocks restore the scene)."""
        if self._reader is None or not (self._cancel or _cancel_requested):
            return False
        self._reader.close()
        self._reader = None
        self._report_cancelled()
        return True

    def _report_cancelled(self):
        self.report({"WARNING"}, f"{self.bl_label} cancelled; nothing was changed")

    def _finish(self, context):
        if self._error is not None:
            if isinstance(self._error, _core().Cancelled):
                self._report_cancelled()
            else:
                self.report_failure(self._error)
            return {"CANCELLED"}
        with self.object_mode(context):
            return self.apply(context)

    def invoke_dialog(self, context):
        """For an ``invoke`` that asks for the options first: the dialog's OK then runs the work modal (Esc
        cancels), instead of the blocking ``execute`` Blender would call."""
        self._after_dialog = True
        return context.window_manager.invoke_props_dialog(self)

    def execute(self, context):
        if getattr(self, "_after_dialog", False):
            self._after_dialog = False
            return self._invoke_modal(context)
        if not self._start(context):
            return {"CANCELLED"}
        wm = context.window_manager
        wm.progress_begin(0, 100)
        try:
            while self._reader is not None:
                if self._cancel_reading():
                    return {"CANCELLED"}
                self._read_some(context, 0.05)
                wm.progress_update(int(100 * self._fraction))
            while self._thread is not None and self._thread.is_alive():
                self._thread.join(0.05)
                wm.progress_update(int(100 * self._fraction))
            wm.progress_update(int(100 * self._fraction))
        finally:
            wm.progress_end()
        return self._finish(context)

    def invoke(self, context, event):
        return self._invoke_modal(context)

    def _invoke_modal(self, context):
        if not self._start(context):
            return {"CANCELLED"}
        wm = context.window_manager
        self._timer = wm.event_timer_add(0.1, window=context.window)
        wm.modal_handler_add(self)
        wm.progress_begin(0, 100)
        return {"RUNNING_MODAL"}

    def modal(self, context, event):
        if event.type == "ESC" or _cancel_requested:
            self._cancel = True
        if event.type != "TIMER":
            return {"RUNNING_MODAL"}
        wm = context.window_manager
        cancelled = self._cancel_reading()
        if not cancelled and self._reader is not None:
            self._read_some(context, 0.1)   # a tenth of a second of reading per tick keeps Blender responsive
        if not cancelled and self._busy():
            wm.progress_update(int(100 * self._fraction))
            wm.stokes_cage_progress = max(self._fraction, 1e-3)
            for area in context.screen.areas if context.screen else []:
                if area.type == "VIEW_3D":
                    area.tag_redraw()
            if context.workspace is not None:
                context.workspace.status_text_set(self.status())
            return {"RUNNING_MODAL"}
        wm.event_timer_remove(self._timer)
        wm.progress_end()
        wm.stokes_cage_progress = 0.0
        if context.workspace is not None:
            context.workspace.status_text_set(None)
        return {"CANCELLED"} if cancelled else self._finish(context)
