"""The add-on: the operator ``object.intrimorph_morph`` (Object ▸ Animation ▸ Intrinsic
Morph) and its registration.

With two mesh objects selected and the target active, it morphs the other one into the
active one; with a shape key named, it morphs the active object's Basis into that key; with
"Through All Shape Keys", through every shape key in order (a keyframe sequence). The
in-betweens go to a new object as animated shape keys (``scene.add_morph_object``),
starting at the scene's first frame. In Blender's window the morph runs in a worker thread
while a modal timer shows its progress in the status bar; Esc cancels it and leaves
nothing behind. From scripts and in background mode it runs at once.
"""

# No `from __future__ import annotations`: Blender reads the operator's properties from
# its class annotations, which must be the property objects themselves.

from typing import Any

import bpy  # type: ignore[import-not-found]

from ..errors import BlenderObjectError, IntrimorphError, InvalidMeshError
from ..mesh import Mesh
from ..morph import DEFAULT_METHOD, METHODS
from .job import MorphCancelledError, MorphJob, MorphResult
from .scene import (
    add_morph_object,
    check_frames,
    evaluated_mesh,
    shape_key_meshes,
    shape_key_sequence,
)

#: Seconds between two looks at a running morph (progress, Esc).
POLL_SECONDS = 0.1

METHOD_ITEMS = [(method, method, f"interpolation method {method}") for method in METHODS]


def morph_inputs(operator: Any, context: Any) -> tuple[list[Mesh], str]:
    """The meshes to morph through (the first and last are the ends: two, or more for a
    keyframe sequence), and the name of the object that will hold the morph."""
    active = context.active_object
    if active is None:
        raise BlenderObjectError("no active object: select a mesh object")
    if operator.all_shape_keys:
        return shape_key_sequence(active), f"{active.name} through its shape keys"
    if operator.shape_key:
        basis, key = shape_key_meshes(active, operator.shape_key)
        return [basis, key], f"{active.name} Basis to {operator.shape_key}"
    others = [item for item in context.selected_objects if item != active]
    if len(others) != 1:
        raise BlenderObjectError(
            f"select two mesh objects, the target ({active.name}) active, or name a shape "
            f"key of {active.name} (selected: {len(others) + 1})"
        )
    depsgraph = context.evaluated_depsgraph_get()
    try:
        source = evaluated_mesh(others[0], depsgraph)
        target = evaluated_mesh(active, depsgraph)
    except InvalidMeshError as error:
        if error.rule != "open_boundary":
            raise
        # Meshes imported from formats that split vertices at UV seams arrive open.
        hint = "; if it is split at seams, Merge by Distance (Edit Mode) closes it"
        raise type(error)(f"{error}{hint}", error.rule) from None
    return [source, target], f"{others[0].name} to {active.name}"


class INTRIMORPH_OT_morph(bpy.types.Operator):  # type: ignore[misc]
    """The operator: two objects (or a Basis and a shape key) in, a new animated object out.
    ``execute`` runs at once; ``invoke`` in a window starts a worker thread and a modal
    timer (progress in the status bar, Esc cancels)."""

    bl_idname = "object.intrimorph_morph"
    bl_label = "Intrinsic Morph"
    bl_description = (
        "Morph the selected mesh into the active one, or the active object's Basis into a "
        "shape key, by interpolating intrinsic shape parameters; the in-betweens become a "
        "new object's animated shape keys"
    )
    bl_options = {"REGISTER", "UNDO"}

    frames: bpy.props.IntProperty(  # type: ignore[valid-type]
        name="Frames",
        description="Number of frames, the two ends included (t = k / (frames − 1))",
        default=11,
        min=2,
        soft_max=250,
    )
    method: bpy.props.EnumProperty(  # type: ignore[valid-type]
        name="Method", items=METHOD_ITEMS, default=DEFAULT_METHOD
    )
    refine: bpy.props.IntProperty(  # type: ignore[valid-type]
        name="Refine",
        description="intrinsic: Gauss–Newton steps per frame towards the lerped edge lengths "
        "and dihedral angles",
        default=0,
        min=0,
        soft_max=10,
    )
    shape_key: bpy.props.StringProperty(  # type: ignore[valid-type]
        name="Shape Key",
        description="Morph the active object's Basis into this shape key instead of the "
        "selected object into the active one (empty: two objects)",
        default="",
    )
    all_shape_keys: bpy.props.BoolProperty(  # type: ignore[valid-type]
        name="Through All Shape Keys",
        description="Morph the active object's Basis through every shape key in order, a "
        "keyframe sequence on a C1 spline of the intrinsic parameters (intrinsic or linear)",
        default=False,
    )

    @classmethod
    def poll(cls, context: Any) -> bool:
        active = context.active_object
        return bool(active is not None and active.type == "MESH" and context.mode == "OBJECT")

    def draw(self, context: Any) -> None:
        layout = self.layout
        layout.prop(self, "frames")
        layout.prop(self, "method")
        layout.prop(self, "refine")
        active = context.active_object
        keys = active.data.shape_keys if active is not None else None
        if keys is not None:
            layout.prop(self, "all_shape_keys")
            if not self.all_shape_keys:
                layout.prop_search(self, "shape_key", keys, "key_blocks")

    def execute(self, context: Any) -> set[str]:
        """Runs the whole morph at once (scripts, background mode, Adjust Last Operation)."""
        try:
            job = self._job(context)
            result = job.run()
        except (IntrimorphError, ValueError) as error:
            self.report({"ERROR"}, str(error))
            return {"CANCELLED"}
        self._finish(context, result)
        return {"FINISHED"}

    def invoke(self, context: Any, event: Any) -> set[str]:
        if bpy.app.background or context.window is None:
            return self.execute(context)  # type: ignore[no-any-return]
        return self._start(context)

    def _start(self, context: Any) -> set[str]:
        """Reads the inputs, starts the worker and the timer that :meth:`modal` answers."""
        try:
            self._running = self._job(context)
        except (IntrimorphError, ValueError) as error:
            self.report({"ERROR"}, str(error))
            return {"CANCELLED"}
        self._running.start()
        manager = context.window_manager
        manager.progress_begin(0, self._running.total)
        self._timer = manager.event_timer_add(POLL_SECONDS, window=context.window)
        manager.modal_handler_add(self)
        self._show_status(context)
        return {"RUNNING_MODAL"}

    def modal(self, context: Any, event: Any) -> set[str]:
        job = self._running
        if event.type == "ESC":
            job.cancel()
            self._stop(context)
            self.report({"WARNING"}, "Intrinsic Morph cancelled: nothing was created")
            return {"CANCELLED"}
        if event.type != "TIMER":
            return {"PASS_THROUGH"}
        if not job.finished:
            context.window_manager.progress_update(job.done)
            self._show_status(context)
            return {"RUNNING_MODAL"}
        self._stop(context)
        if job.result is None:
            error = job.error
            if isinstance(error, MorphCancelledError):
                return {"CANCELLED"}
            self.report({"ERROR"}, str(error) or type(error).__name__)
            return {"CANCELLED"}
        self._finish(context, job.result)
        return {"FINISHED"}

    def _job(self, context: Any) -> MorphJob:
        meshes, self._name = morph_inputs(self, context)
        return MorphJob(
            meshes[0],
            meshes[-1],
            frames=self.frames,
            method=self.method,
            refine=self.refine,
            through=tuple(meshes[1:-1]),
        )

    def _show_status(self, context: Any) -> None:
        job = self._running
        if job.stage == "planning":
            text = f"Intrinsic Morph: planning {job.method} (Esc to cancel)"
        else:
            text = f"Intrinsic Morph: {job.done} of {job.total} frames (Esc to cancel)"
        context.workspace.status_text_set(text)

    def _stop(self, context: Any) -> None:
        manager = context.window_manager
        manager.event_timer_remove(self._timer)
        manager.progress_end()
        context.workspace.status_text_set(None)

    def _finish(self, context: Any, result: MorphResult) -> None:
        scene = context.scene
        start = scene.frame_start
        frames = check_frames(result.mesh, result.frames)
        created = add_morph_object(
            bpy, context.collection, self._name, result.mesh, frames, start_frame=start
        )
        last = start + len(result.frames) - 1
        if scene.frame_end < last:
            scene.frame_end = last
        for selected in context.selected_objects:
            selected.select_set(False)
        created.select_set(True)
        context.view_layer.objects.active = created
        for note in result.notes:
            self.report({"WARNING"}, note)
        self.report(
            {"INFO"},
            f"{created.name}: {len(result.frames)} frames ({self.method}) at frames {start}–{last}",
        )


def menu_entry(menu: Any, context: Any) -> None:
    menu.layout.operator(INTRIMORPH_OT_morph.bl_idname)


def register() -> None:
    bpy.utils.register_class(INTRIMORPH_OT_morph)
    bpy.types.VIEW3D_MT_object_animation.append(menu_entry)


def unregister() -> None:
    bpy.types.VIEW3D_MT_object_animation.remove(menu_entry)
    bpy.utils.unregister_class(INTRIMORPH_OT_morph)
