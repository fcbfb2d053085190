"""The add-on's options (report annex A.2) and its sidebar panel."""

import bpy
from bpy.props import BoolProperty, EnumProperty, FloatProperty


class CroquisSettings(bpy.types.PropertyGroup):
    backend: EnumProperty(name="Backend", items=[
        ("cpu", "CPU", "Croquis's fastest CPU drivers"),
        ("auto", "Auto", "Large batches to a Vulkan GPU when one opens, the rest on the CPU"),
        ("vulkan", "Vulkan", "The Vulkan compute backend only"),
    ], default="cpu")
    timing: EnumProperty(name="Timing", items=[
        ("UNIFORM", "Uniform", "Frames spread evenly along the stroke"),
        ("RHYTHM", "Drawing rhythm", "Frames follow the stroke's drawing speed"),
    ], default="UNIFORM")
    rdp_tolerance: FloatProperty(name="Key tolerance %", default=5.0, min=0.0, max=100.0,
                                 description="Ramer-Douglas-Peucker tolerance of the key reduction")
    keep_keys: BoolProperty(name="Keep keys", description="Keep only the keyframes already set")
    allow_key_addition: BoolProperty(name="Add keys", description="With Keep keys, add keys where needed")
    follow: BoolProperty(name="Chain follows", default=True, description="FABRIK carries the chain")
    lock_x: BoolProperty(name="X")
    lock_y: BoolProperty(name="Y")
    lock_z: BoolProperty(name="Z")
    lock_local: BoolProperty(name="Local", description="Lock the bone's own axes")
    fit_stroke: BoolProperty(name="Fit stroke", description="Fit the line of action with a cubic Bézier")
    stretch: BoolProperty(name="Squash and stretch")
    in_place: BoolProperty(name="In place", description="Keep the root where it is")
    reach: FloatProperty(name="Reach (px)", default=60.0, min=1.0, max=1000.0,
                         description="A live stroke starts on the active bone (else the nearest joint) within this distance")


class CROQUIS_PT_panel(bpy.types.Panel):
    bl_label = "Croquis"
    bl_space_type = "VIEW_3D"
    bl_region_type = "UI"
    bl_category = "Croquis"

    def draw(self, context):
        props, layout = context.scene.croquis, self.layout
        layout.prop(props, "backend")
        box = layout.box()
        box.label(text="Trajectory")
        box.prop(props, "timing")
        box.prop(props, "rdp_tolerance")
        row = box.row()
        row.prop(props, "keep_keys")
        row.prop(props, "allow_key_addition")
        box.prop(props, "follow")
        row = box.row(align=True)
        row.label(text="Lock")
        for axis in ("lock_x", "lock_y", "lock_z", "lock_local"):
            row.prop(props, axis, toggle=True)
        row = box.row()
        row.operator("croquis.draw_trajectory", icon="GREASEPENCIL")
        row.operator("croquis.redraw_trajectory")
        box = layout.box()
        box.label(text="Line of action")
        row = box.row()
        row.prop(props, "fit_stroke")
        row.prop(props, "stretch")
        box.prop(props, "in_place")
        row = box.row()
        row.operator("croquis.draw_line_of_action", icon="GREASEPENCIL")
        row.operator("croquis.pose_line_of_action")
        row = box.row()
        row.operator("croquis.draw_bodyline_pick", icon="GREASEPENCIL")
        row.operator("croquis.pick_bodyline")
        layout.prop(props, "reach")
        layout.operator("croquis.import_file")
