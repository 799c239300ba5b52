"""What the operators over a frame range of the active bound mesh share (Bake, Fit Cage to Sequence): the
poll, Start and End, and the options dialog that starts from the scene's range and then runs the work
modal (worker.Worker.invoke_dialog), so Esc can stop it."""
from bpy.props import IntProperty

from .. import storage


class BoundMeshFrameRange:
    frame_start: IntProperty(name="Start", default=1)
    frame_end: IntProperty(name="End", default=250)

    @classmethod
    def poll(cls, context):
        o = context.active_object
        return o is not None and storage.is_bound(o)

    def invoke(self, context, event):
        self.frame_start, self.frame_end = context.scene.frame_start, context.scene.frame_end
        return self.invoke_dialog(context)
