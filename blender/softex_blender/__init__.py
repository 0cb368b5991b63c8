"""softex for Blender: import softex scenes as meshes that keep their exact ``<f,h,c>``.

*File › Import › softex scene (.toml/.json)* polygonizes the scene with the bundled ``softex``
Python package and builds, under one empty that turns softex's y-up world into Blender's z-up:

* the surface, a mesh with the POINT ``FLOAT_VECTOR`` attribute ``fhc`` (softex's texture
  coordinates, exactly as ``softex mesh`` writes them), the BYTE_COLOR attribute
  ``softex_color`` (the surface texture's colour at each vertex, sRGB) and softex's normals;
* a material whose node tree reads ``fhc`` with an Attribute node and rebuilds the scene's
  surface texture from Blender nodes (material.py);
* one empty per key: moving it re-polygonizes the surface (a depsgraph handler, debounced);
* the scene's camera and lights.

An animated scene is re-polygonized on every frame change; *Bake* (the softex panel of the
object's properties) instead stores every frame's mesh in the .blend, one object per frame
shown only on its frame, so that a render farm needs neither the add-on nor softex.
"""

from __future__ import annotations

import json
import math
import os
import time
from typing import Any

import bpy
from bpy.app.handlers import persistent
from bpy.props import BoolProperty, FloatProperty, StringProperty
from bpy_extras.io_utils import ImportHelper
from mathutils import Matrix, Vector

from . import material as _material

FHC = "fhc"
COLOR = "softex_color"
DEBOUNCE_S = 0.15

# softex.Scene per surface object (by pointer), with the scene text it was read from.
_scenes: dict[int, tuple[str, Any]] = {}
_pending: set[str] = set()  # surface objects whose keys were moved
_last_edit = 0.0
_busy = False  # our own edits must not look like the user's


def _softex() -> Any:
    import softex  # the extension's bundled wheel (or any softex on sys.path)

    return softex


# ---- the scene behind a surface ---------------------------------------------------------------


def scene_of(obj: bpy.types.Object) -> Any:
    """The ``softex.Scene`` of a surface object (read from its stored scene, cached)."""
    text = obj["softex_scene"]
    cached = _scenes.get(obj.as_pointer())
    if cached is None or cached[0] != text:
        scene = _softex().Scene.from_dict(json.loads(text), name=obj.get("softex_source", "<dict>"))
        cached = (text, scene)
        _scenes[obj.as_pointer()] = cached
    return cached[1]


def time_of_frame(obj: bpy.types.Object, frame: float) -> float:
    """softex time (seconds) of a Blender frame: frame ``softex_frame_start`` is t = 0."""
    t = (frame - obj.get("softex_frame_start", 1)) / obj.get("softex_fps", 24.0)
    return min(max(t, 0.0), obj.get("softex_duration", 0.0))


def set_mesh(me: bpy.types.Mesh, m: Any) -> None:
    """Replace ``me``'s geometry with softex's mesh ``m``: positions, triangles, the ``fhc`` and
    ``softex_color`` attributes and custom normals (the field's gradient)."""
    import numpy as np

    verts, faces = m.vertices, m.faces
    nv, nf = len(verts), len(faces)
    me.clear_geometry()
    me.vertices.add(nv)
    me.vertices.foreach_set("co", verts.ravel())
    me.loops.add(3 * nf)
    me.loops.foreach_set("vertex_index", faces.astype(np.int32).ravel())
    me.polygons.add(nf)
    me.polygons.foreach_set("loop_start", np.arange(0, 3 * nf, 3, dtype=np.int32))
    me.update(calc_edges=True)
    attr = me.attributes.get(FHC) or me.attributes.new(FHC, "FLOAT_VECTOR", "POINT")
    attr.data.foreach_set("vector", m.fhc.ravel())
    colors = m.colors
    if colors is not None:
        ca = me.color_attributes.get(COLOR) or me.color_attributes.new(COLOR, "BYTE_COLOR", "POINT")
        rgba = np.ones((nv, 4), dtype=np.float32)
        rgba[:, :3] = colors / np.float32(255.0)
        ca.data.foreach_set("color_srgb", rgba.ravel())
        me.color_attributes.active_color = ca
    me.shade_smooth()
    me.normals_split_custom_set_from_vertices(m.normals.astype(np.float64))
    me.update()


def polygonize(obj: bpy.types.Object, t: float | None = None) -> None:
    """Re-polygonize a surface object at softex time ``t`` (its current frame's when None) and
    move its key empties to the keys' places at that time."""
    global _busy
    scene = scene_of(obj)
    if t is None:
        t = time_of_frame(obj, bpy.context.scene.frame_current)
    cell = obj.get("softex_cell", 0.0) or None
    m = scene.mesh(cell=cell, time=t, colors=True)
    _busy = True
    try:
        set_mesh(obj.data, m)
        obj["softex_time"] = t
        keys = scene.at(t).keys if scene.animated else scene.keys
        for e in key_empties(obj):
            k = keys[e["softex_key"]]
            e.location = k["position"]
            e["softex_shown"] = list(k["position"])
    finally:
        _busy = False


def key_empties(obj: bpy.types.Object) -> list[bpy.types.Object]:
    return [e for e in bpy.data.objects if e.get("softex_surface") == obj and "softex_key" in e]


def surfaces() -> list[bpy.types.Object]:
    return [o for o in bpy.data.objects if o.type == "MESH" and "softex_scene" in o]


# ---- moving keys ------------------------------------------------------------------------------


def apply_key_edits(obj: bpy.types.Object) -> bool:
    """Move the scene's keys by how far their empties were moved; re-polygonize if any was.

    A key with a ``position`` track has the whole track shifted (every keyframe), so an
    animated key keeps its motion; otherwise its ``position`` is moved.
    """
    d = json.loads(obj["softex_scene"])
    keys, tracks = d.get("key", []), d.get("track", [])
    changed = False
    for e in key_empties(obj):
        shown = Vector(e.get("softex_shown", e.location))
        delta = Vector(e.location) - shown
        if delta.length < 1e-7:
            continue
        changed = True
        k = keys[e["softex_key"]]
        target = f"key.{k.get('name')}.position"
        track = next((tr for tr in tracks if tr.get("target") == target), None)
        if track is not None and all(isinstance(kf, list) and len(kf) == 2 for kf in track.get("keys", [])):
            for kf in track["keys"]:
                kf[1] = [a + b for a, b in zip(kf[1], delta)]
        else:
            k["position"] = [a + b for a, b in zip(k.get("position", [0.0, 0.0, 0.0]), delta)]
    if changed:
        obj["softex_scene"] = json.dumps(d)
        polygonize(obj, obj.get("softex_time", 0.0))
    return changed


def flush() -> None:
    """Re-polygonize every surface whose keys were moved (the debounce timer calls this)."""
    while _pending:
        name = _pending.pop()
        obj = bpy.data.objects.get(name)
        if obj is not None and "softex_scene" in obj:
            apply_key_edits(obj)


def _timer() -> float | None:
    if time.monotonic() - _last_edit < DEBOUNCE_S:
        return DEBOUNCE_S  # still being dragged: wait until it rests
    flush()
    return None


@persistent
def _on_depsgraph(scene: bpy.types.Scene, depsgraph: bpy.types.Depsgraph) -> None:
    global _last_edit
    if _busy:
        return
    for u in depsgraph.updates:
        ob = getattr(u.id, "original", None)
        if not isinstance(ob, bpy.types.Object) or not u.is_updated_transform or "softex_key" not in ob:
            continue
        surf = ob.get("softex_surface")
        if surf is None or (Vector(ob.location) - Vector(ob.get("softex_shown", ob.location))).length < 1e-7:
            continue
        _pending.add(surf.name)
        _last_edit = time.monotonic()
        if not bpy.app.timers.is_registered(_timer):
            bpy.app.timers.register(_timer, first_interval=DEBOUNCE_S)


@persistent
def _on_frame(scene: bpy.types.Scene, *_: Any) -> None:
    for obj in surfaces():
        if obj.get("softex_live", True) and not obj.get("softex_baked", False) and scene_of(obj).animated:
            t = time_of_frame(obj, scene.frame_current + scene.frame_subframe)
            if abs(t - obj.get("softex_time", -1.0)) > 1e-9:
                polygonize(obj, t)


@persistent
def _on_load(*_: Any) -> None:
    _scenes.clear()
    _pending.clear()


# ---- import -----------------------------------------------------------------------------------


def _look_at(position: Vector, target: Vector, up: Vector) -> Matrix:
    """A camera's matrix (it looks along −Z, +Y up) in softex's world."""
    forward = (target - position).normalized()
    right = forward.cross(up).normalized()
    true_up = right.cross(forward)
    m = Matrix((right, true_up, -forward)).transposed().to_4x4()
    m.translation = position
    return m


def import_scene(
    filepath: str,
    context: Any = None,
    cell: float = 0.0,
    keys: bool = True,
    camera: bool = True,
    lights: bool = True,
    exact_noise: bool = True,
) -> bpy.types.Object:
    """Import a softex scene file; returns the surface object. Raises ``softex.SceneError``."""
    context = context or bpy.context
    softex = _softex()
    scene = softex.load(filepath)
    d = scene.to_dict()
    stem = os.path.splitext(os.path.basename(filepath))[0]
    coll = context.scene.collection

    # softex's world is y-up, Blender's z-up: one empty turns it (x, y, z) -> (x, -z, y), as
    # Blender's glTF importer does, and everything softex lies inside it in softex's units.
    root = bpy.data.objects.new(f"softex {stem}", None)
    root.empty_display_type = "ARROWS"
    root.rotation_euler = (math.pi / 2.0, 0.0, 0.0)
    coll.objects.link(root)

    me = bpy.data.meshes.new(stem)
    obj = bpy.data.objects.new(stem, me)
    obj.parent = root
    coll.objects.link(obj)
    obj["softex_scene"] = json.dumps(d)
    obj["softex_source"] = os.path.abspath(filepath)
    obj["softex_cell"] = float(cell)
    obj["softex_fps"] = float(scene.fps)
    obj["softex_duration"] = float(scene.duration)
    obj["softex_frame_start"] = 1
    obj["softex_live"] = True
    obj["softex_baked"] = False

    mat = bpy.data.materials.new(f"softex {stem}")
    info = _material.build_material(mat, d, COLOR, exact_noise)
    mat["softex_texture"] = json.dumps(info)
    me.materials.append(mat)

    if keys:
        for i, k in enumerate(scene.keys):
            e = bpy.data.objects.new(f"key {k.get('name') or i}", None)
            e.empty_display_type = "SPHERE"
            e.empty_display_size = float(k["radius"]) * 0.25
            e.parent = root
            e["softex_key"] = i
            e["softex_surface"] = obj
            coll.objects.link(e)

    if scene.animated:
        r = context.scene.render
        fps = round(scene.fps)
        r.fps, r.fps_base = max(fps, 1), max(fps, 1) / scene.fps
        context.scene.frame_start = 1
        context.scene.frame_end = scene.frame_count
    t = time_of_frame(obj, context.scene.frame_current) if scene.animated else 0.0
    polygonize(obj, t)

    if camera:
        _add_camera(context, root, d, obj, stem)
    if lights:
        _add_lights(context, root, d, stem)
    context.view_layer.objects.active = obj
    return obj


def _add_camera(context: Any, root: Any, d: dict, obj: Any, stem: str) -> None:
    cam = d.get("camera")
    data = bpy.data.cameras.new(f"softex {stem}")
    data.sensor_fit = "VERTICAL"
    if cam is None:
        # softex's framing (docs/scene-format.md): from [0.25, 0.35, 1], 35°, the bounding
        # sphere (here the mesh's) fitting the narrower side with 5% to spare.
        pts = [Vector(v.co) for v in obj.data.vertices] or [Vector()]
        lo = Vector([min(p[i] for p in pts) for i in range(3)])
        hi = Vector([max(p[i] for p in pts) for i in range(3)])
        centre, radius = (lo + hi) / 2.0, max((hi - lo).length / 2.0, 1e-3)
        w, h = d.get("render", {}).get("width", 640), d.get("render", {}).get("height", 480)
        half = math.radians(35.0) / 2.0
        if w < h:
            half = math.atan(math.tan(half) * w / h)
        dist = radius * 1.05 / math.sin(half)
        cam = {"position": list(centre + Vector((0.25, 0.35, 1.0)).normalized() * dist), "look_at": list(centre)}
    if cam.get("projection", "perspective") == "orthographic":
        data.type = "ORTHO"
        data.ortho_scale = float(cam["height"])
    else:
        data.angle_y = math.radians(float(cam.get("fov", 35.0)))
    c = bpy.data.objects.new(f"softex camera {stem}", data)
    c.parent = root
    c.matrix_basis = _look_at(
        Vector(cam["position"]), Vector(cam.get("look_at", [0.0, 0.0, 0.0])), Vector(cam.get("up", [0.0, 1.0, 0.0]))
    )
    context.scene.collection.objects.link(c)
    context.scene.camera = c
    r = d.get("render", {})
    context.scene.render.resolution_x = int(r.get("width", 640))
    context.scene.render.resolution_y = int(r.get("height", 480))


def _add_lights(context: Any, root: Any, d: dict, stem: str) -> None:
    lights = d.get("light") or [
        {"direction": [0.6, -0.8, -0.5], "intensity": 0.9, "color": "#fff5e6"},
        {"direction": [-0.7, -0.2, -0.4], "intensity": 0.3, "color": "#dde6ff"},
    ]
    for i, li in enumerate(lights):
        rgb = _material.color(li.get("color", [1.0, 1.0, 1.0]))
        intensity = float(li.get("intensity", 1.0))
        if li.get("type", "directional") == "point":
            data = bpy.data.lights.new(f"softex light {i}", "POINT")
            pos = Vector(li["position"])
            # softex's point lights do not fall off: match the irradiance at the origin.
            data.energy = 4.0 * math.pi**2 * max(pos.length, 1.0) ** 2 * intensity
        else:
            data = bpy.data.lights.new(f"softex light {i}", "SUN")
            # Cycles' Lambert is albedo/π · E cos θ; softex's albedo · I cos θ: E = π I.
            data.energy = math.pi * intensity
        data.color = rgb
        lo = bpy.data.objects.new(f"softex light {i} {stem}", data)
        lo.parent = root
        if data.type == "SUN":
            lo.rotation_mode = "QUATERNION"
            lo.rotation_quaternion = Vector((0.0, 0.0, -1.0)).rotation_difference(Vector(li["direction"]).normalized())
        else:
            lo.location = li["position"]
        context.scene.collection.objects.link(lo)
    # The world: softex's ambient light lights the surface, its background is what the camera sees.
    world = context.scene.world or bpy.data.worlds.new("softex")
    context.scene.world = world
    if bpy.app.version < (5, 0, 0):
        world.use_nodes = True
    nt = world.node_tree
    nt.nodes.clear()
    out = nt.nodes.new("ShaderNodeOutputWorld")
    amb, bg = nt.nodes.new("ShaderNodeBackground"), nt.nodes.new("ShaderNodeBackground")
    amb.inputs["Color"].default_value = (*_material.color(d.get("ambient", [0.12, 0.12, 0.12])), 1.0)
    bg.inputs["Color"].default_value = (*_material.color(d.get("background", "#1d2330")), 1.0)
    path, mix = nt.nodes.new("ShaderNodeLightPath"), nt.nodes.new("ShaderNodeMixShader")
    nt.links.new(path.outputs["Is Camera Ray"], mix.inputs["Fac"])
    nt.links.new(amb.outputs["Background"], mix.inputs[1])
    nt.links.new(bg.outputs["Background"], mix.inputs[2])
    nt.links.new(mix.outputs["Shader"], out.inputs["Surface"])


# ---- baking -----------------------------------------------------------------------------------


def bake(obj: bpy.types.Object, context: Any = None) -> bpy.types.Collection:
    """Store every frame's mesh (scene frame_start..frame_end) in the .blend: a collection
    ``softex bake <name>`` with one object per frame, each visible (viewport and render) only on
    its own frame by keyframed visibility, so no handler is needed to render it; the live
    surface is hidden and no longer re-polygonized."""
    context = context or bpy.context
    sc = context.scene
    unbake(obj)
    coll = bpy.data.collections.new(f"softex bake {obj.name}")
    sc.collection.children.link(coll)
    scene = scene_of(obj)
    cell = obj.get("softex_cell", 0.0) or None
    for frame in range(sc.frame_start, sc.frame_end + 1):
        m = scene.mesh(cell=cell, time=time_of_frame(obj, frame), colors=True)
        me = bpy.data.meshes.new(f"{obj.name} {frame:04d}")
        set_mesh(me, m)
        for mat in obj.data.materials:
            me.materials.append(mat)
        fo = bpy.data.objects.new(me.name, me)
        fo.parent = obj.parent
        fo.matrix_parent_inverse = obj.matrix_parent_inverse.copy()
        fo["softex_frame"] = frame
        coll.objects.link(fo)
        for f, hidden in ((frame - 1, True), (frame, False), (frame + 1, True)):
            fo.hide_render = fo.hide_viewport = hidden
            fo.keyframe_insert("hide_render", frame=f)
            fo.keyframe_insert("hide_viewport", frame=f)
    obj["softex_baked"] = True
    obj["softex_bake"] = coll
    obj.hide_render = obj.hide_viewport = True
    sc.frame_set(sc.frame_current)
    return coll


def unbake(obj: bpy.types.Object) -> None:
    """Remove a bake and bring the live surface back."""
    coll = obj.get("softex_bake")
    if coll is not None:
        for o in list(coll.objects):
            me = o.data
            bpy.data.objects.remove(o)
            bpy.data.meshes.remove(me)
        bpy.data.collections.remove(coll)
        del obj["softex_bake"]
    obj["softex_baked"] = False
    obj.hide_render = obj.hide_viewport = False


# ---- UI ---------------------------------------------------------------------------------------


class IMPORT_SCENE_OT_softex(bpy.types.Operator, ImportHelper):
    """Import a softex scene: its surface with <f,h,c>, texture material, keys, camera, lights"""

    bl_idname = "import_scene.softex"
    bl_label = "Import softex scene"
    bl_options = {"REGISTER", "UNDO", "PRESET"}

    filename_ext = ".toml"
    filter_glob: StringProperty(default="*.toml;*.json", options={"HIDDEN"})  # type: ignore[valid-type]
    cell: FloatProperty(  # type: ignore[valid-type]
        name="Cell", description="Polygonizer cell size (0: softex's default)", default=0.0, min=0.0
    )
    keys: BoolProperty(name="Key empties", default=True)  # type: ignore[valid-type]
    camera: BoolProperty(name="Camera", default=True)  # type: ignore[valid-type]
    lights: BoolProperty(name="Lights and world", default=True)  # type: ignore[valid-type]
    exact_noise: BoolProperty(  # type: ignore[valid-type]
        name="Exact noise",
        description="Perlin's improved noise as softex has it (about 160 nodes an octave); "
        "off: Blender's Noise Texture, approximate but quicker for EEVEE to compile",
        default=True,
    )

    def execute(self, context: Any) -> set[str]:
        try:
            # (The property is a float32: 0.04 arrives as 0.0399999991; its 7 digits are meant.)
            import_scene(
                self.filepath,
                context,
                cell=float(f"{self.cell:.7g}"),
                keys=self.keys,
                camera=self.camera,
                lights=self.lights,
                exact_noise=self.exact_noise,
            )
        except ImportError as e:
            self.report({"ERROR"}, f"softex: the softex Python package is missing ({e})")
            return {"CANCELLED"}
        except (ValueError, OSError) as e:  # softex.SceneError is a ValueError
            self.report({"ERROR"}, str(e))
            return {"CANCELLED"}
        return {"FINISHED"}


class _SurfaceOperator:
    @classmethod
    def poll(cls, context: Any) -> bool:
        return context.object is not None and "softex_scene" in context.object


class SOFTEX_OT_bake(_SurfaceOperator, bpy.types.Operator):
    """Store every frame's mesh in the .blend (one object per frame), for render farms"""

    bl_idname = "softex.bake"
    bl_label = "Bake softex frames"
    bl_options = {"REGISTER", "UNDO"}

    def execute(self, context: Any) -> set[str]:
        coll = bake(context.object, context)
        self.report({"INFO"}, f"softex: baked {len(coll.objects)} frames")
        return {"FINISHED"}


class SOFTEX_OT_unbake(_SurfaceOperator, bpy.types.Operator):
    """Remove the baked frames and go back to re-polygonizing on frame change"""

    bl_idname = "softex.unbake"
    bl_label = "Remove softex bake"
    bl_options = {"REGISTER", "UNDO"}

    def execute(self, context: Any) -> set[str]:
        unbake(context.object)
        polygonize(context.object)
        return {"FINISHED"}


class SOFTEX_OT_polygonize(_SurfaceOperator, bpy.types.Operator):
    """Polygonize the surface again (after changing the cell size)"""

    bl_idname = "softex.polygonize"
    bl_label = "Re-polygonize"
    bl_options = {"REGISTER", "UNDO"}

    def execute(self, context: Any) -> set[str]:
        polygonize(context.object)
        return {"FINISHED"}


class OBJECT_PT_softex(bpy.types.Panel):
    bl_label = "softex"
    bl_space_type = "PROPERTIES"
    bl_region_type = "WINDOW"
    bl_context = "object"

    @classmethod
    def poll(cls, context: Any) -> bool:
        return context.object is not None and "softex_scene" in context.object

    def draw(self, context: Any) -> None:
        obj, col = context.object, self.layout.column()
        col.label(text=os.path.basename(obj.get("softex_source", "")))
        col.prop(obj, '["softex_cell"]', text="Cell (0: default)")
        col.prop(obj, '["softex_live"]', text="Re-polygonize on frame change")
        col.operator(SOFTEX_OT_polygonize.bl_idname)
        if obj.get("softex_baked"):
            col.operator(SOFTEX_OT_unbake.bl_idname)
        else:
            col.operator(SOFTEX_OT_bake.bl_idname)


def _menu(self: Any, context: Any) -> None:
    self.layout.operator(IMPORT_SCENE_OT_softex.bl_idname, text="softex scene (.toml/.json)")


_classes = (IMPORT_SCENE_OT_softex, SOFTEX_OT_bake, SOFTEX_OT_unbake, SOFTEX_OT_polygonize, OBJECT_PT_softex)
_handlers = (
    (bpy.app.handlers.frame_change_pre, _on_frame),
    (bpy.app.handlers.depsgraph_update_post, _on_depsgraph),
    (bpy.app.handlers.load_post, _on_load),
)


def register() -> None:
    for c in _classes:
        bpy.utils.register_class(c)
    bpy.types.TOPBAR_MT_file_import.append(_menu)
    for lst, fn in _handlers:
        if fn not in lst:
            lst.append(fn)


def unregister() -> None:
    for lst, fn in _handlers:
        if fn in lst:
            lst.remove(fn)
    if bpy.app.timers.is_registered(_timer):
        bpy.app.timers.unregister(_timer)
    bpy.types.TOPBAR_MT_file_import.remove(_menu)
    for c in reversed(_classes):
        bpy.utils.unregister_class(c)
