"""softex textures as Blender shader nodes, reading ``<f,h,c>`` from the mesh's ``fhc`` attribute.

Every softex texture node becomes a small subgraph of Blender's own nodes
(Math, Vector Math, Color Ramp, Mix, Mapping, Voronoi, and the group `softex noise`), so the texture stays attached in
Cycles and EEVEE and can be edited there. The formulas are those of docs/textures.md and
crates/softex/src/texture/nodes/:

* exact (the same formula, in Blender's 32-bit floats): ``solid``, ``constant``,
  ``coordinate``, ``stripes``, ``onion``, ``rings``, ``checks``, ``marble``, ``ramp``, ``mix``,
  ``layers``, ``transform``, and ``noise``, ``fbm``, ``turbulence``, ``granite`` and the warps:
  Perlin's improved noise is the node group ``softex noise`` over a packed table of his
  permutation and gradients;
* approximations: ``cells`` (Blender's Voronoi: other feature points, a random palette pick
  per cell, the mortar from the distance to the cell's edge), bump heights (Blender's Bump
  node, its noise Blender's Noise Texture), and all noise with ``exact_noise=False``.

Anything else (and ``blend = "colours"``, ``texture_at = "vertex"``) falls back to the mesh's
vertex colours, which softex computed exactly at the vertices.

softex renders without texture filtering here: Blender's renderers antialias by sampling.
"""

from __future__ import annotations

import math
from typing import Any

import bpy

LUMA = (0.2126, 0.7152, 0.0722)
# softex's defaults (crates/softex/src/texture/nodes/).
BLACK_WHITE = [[0.0, 0.0, 0.0], [1.0, 1.0, 1.0]]
MARBLE_COLORS = ["#f4f1ec", "#ebe6df", "#b8b0a8", "#3f3b45"]
GRANITE_COLORS = ["#c4bdb6", "#77706c", "#2a2828"]
CELL_COLORS = ["#a8988a", "#8a8580", "#c2b49c", "#9c7a64", "#6e6e74"]
MORTAR_COLOR = "#958f86"
SURFACE_COLOR = "#d9c7ab"

# Which node types are translated exactly, which approximately (docs/blender.md has the table).
APPROXIMATE = {"cells"}  # every other node is the same formula


def srgb_to_linear(c: float) -> float:
    return c / 12.92 if c <= 0.04045 else ((c + 0.055) / 1.055) ** 2.4


def color(value: Any) -> tuple[float, float, float]:
    """A scene colour (``"#rrggbb"`` sRGB, or linear ``[r, g, b]``) as linear RGB."""
    if isinstance(value, str):
        h = value.lstrip("#")
        return tuple(srgb_to_linear(int(h[i : i + 2], 16) / 255.0) for i in (0, 2, 4))  # type: ignore[return-value]
    return (float(value[0]), float(value[1]), float(value[2]))


def direction(node: dict, default_axis: str) -> tuple[float, float, float]:
    if "direction" in node:
        d = [float(v) for v in node["direction"]]
        n = math.sqrt(sum(v * v for v in d))
        return (d[0] / n, d[1] / n, d[2] / n)
    axis = node.get("axis", default_axis)
    return {"f": (1.0, 0.0, 0.0), "h": (0.0, 1.0, 0.0), "c": (0.0, 0.0, 1.0)}[axis]


def scale3(value: Any) -> tuple[float, float, float]:
    if value is None:
        return (1.0, 1.0, 1.0)
    if isinstance(value, (int, float)):
        return (float(value),) * 3  # type: ignore[return-value]
    return (float(value[0]), float(value[1]), float(value[2]))


class Unsupported(Exception):
    """A texture this translator does not build: the material uses the vertex colours."""


class Value:
    """A translated texture: a colour socket (or constant) and a scalar socket (or constant)."""

    def __init__(self, g: "Graph", col: Any = None, scal: Any = None):
        self.g, self._col, self._scal = g, col, scal

    @property
    def color(self) -> Any:
        if self._col is None:  # scalar nodes: the grey clamp(s, 0, 1)
            s = self._scal
            self._col = (min(max(s, 0.0), 1.0),) * 3 if isinstance(s, float) else self.g.clamp01(s)
        return self._col

    @property
    def scalar(self) -> Any:
        if self._scal is None:  # colour nodes: the luminance of the linear colour
            c = self._col
            if isinstance(c, tuple):
                self._scal = sum(a * b for a, b in zip(c, LUMA))
            else:
                self._scal = self.g.vmath("DOT_PRODUCT", c, LUMA, out="Value")
        return self._scal


class Graph:
    """Builds nodes into a material's node tree; sockets or Python constants go in everywhere."""

    def __init__(self, tree: Any, textures: dict, exact_noise: bool = True):
        self.tree, self.textures, self.exact_noise = tree, textures, exact_noise
        self.nodes, self.links = tree.nodes, tree.links
        self.x = 0
        self.memo: dict = {}
        self.used: set[str] = set()
        self.approximate: set[str] = set()
        self.token: Any = None  # the last noise built (see noise)

    def node(self, kind: str, **props: Any) -> Any:
        n = self.nodes.new(kind)
        for k, v in props.items():
            setattr(n, k, v)
        self.x += 1
        n.location = (-300.0 - 40.0 * (self.x % 10), 300.0 * (self.x // 10) - 1500.0)
        n.hide = True
        return n

    def feed(self, socket: Any, value: Any) -> None:
        if hasattr(value, "is_output"):
            self.links.new(value, socket)
        elif isinstance(value, tuple) and socket.type == "RGBA":
            socket.default_value = (*value, 1.0)
        else:
            socket.default_value = value

    def math(self, op: str, a: Any, b: Any = 0.0, clamp: bool = False) -> Any:
        if isinstance(a, float) and isinstance(b, float) and not clamp:
            if op == "MULTIPLY":
                return a * b
            if op == "ADD":
                return a + b
        n = self.node("ShaderNodeMath", operation=op, use_clamp=clamp)
        self.feed(n.inputs[0], a)
        self.feed(n.inputs[1], b)
        return n.outputs[0]

    def clamp01(self, s: Any) -> Any:
        return self.math("ADD", s, 0.0, clamp=True) if not isinstance(s, float) else min(max(s, 0.0), 1.0)

    def vmath(self, op: str, a: Any, b: Any = (0.0, 0.0, 0.0), out: str = "Vector") -> Any:
        n = self.node("ShaderNodeVectorMath", operation=op)
        self.feed(n.inputs[0], a)
        if op not in ("LENGTH", "ABSOLUTE", "FLOOR"):
            self.feed(n.inputs[1], b)
        return n.outputs[out]

    def scale_vec(self, v: Any, s: float) -> Any:
        n = self.node("ShaderNodeVectorMath", operation="SCALE")
        self.feed(n.inputs[0], v)
        self.feed(n.inputs["Scale"], s)
        return n.outputs["Vector"]

    def mix(self, a: Any, b: Any, w: Any) -> Any:
        """``a + w·(b − a)`` on colours (Blender's Mix in mode Mix, unclamped)."""
        n = self.node("ShaderNodeMix", data_type="RGBA", blend_type="MIX", clamp_factor=False)
        self.feed(n.inputs["Factor"], w)
        self.feed([s for s in n.inputs if s.identifier == "A_Color"][0], a)
        self.feed([s for s in n.inputs if s.identifier == "B_Color"][0], b)
        return [s for s in n.outputs if s.type == "RGBA"][0]

    def ramp(self, fac: Any, stops: list, interpolation: str) -> Any:
        """A Color Ramp with ``stops`` = [(position in 0..1, linear rgb)]."""
        n = self.node("ShaderNodeValToRGB")
        cr = n.color_ramp
        cr.interpolation = interpolation
        cr.color_mode = "RGB"
        while len(cr.elements) < len(stops):
            cr.elements.new(0.0)
        while len(cr.elements) > len(stops):
            cr.elements.remove(cr.elements[-1])
        for e, (pos, rgb) in zip(cr.elements, stops):
            e.position = pos
            e.color = (*rgb, 1.0)
        self.feed(n.inputs["Fac"], fac)
        return n.outputs["Color"]

    def pick(self, k: Any, colors: list) -> Any:
        """``colors[k mod n]`` for an integer-valued ``k``: a constant Color Ramp at ``(m + ½)/n``."""
        n = len(colors)
        if n == 1:
            return colors[0]
        m = self.math("FLOORED_MODULO", k, float(n))
        fac = self.math("MULTIPLY", self.math("ADD", m, 0.5), 1.0 / n)
        return self.ramp(fac, [(i / n, c) for i, c in enumerate(colors)], "CONSTANT")

    # -- the noise family: Perlin's improved noise, exactly (a node group and its table) ---------

    def math3(self, op: str, a: Any, b: Any, c: Any) -> Any:
        n = self.node("ShaderNodeMath", operation=op)
        for i, v in enumerate((a, b, c)):
            self.feed(n.inputs[i], v)
        return n.outputs[0]

    def noise(self, p: Any) -> Any:
        """softex's ``noise``: Perlin's improved noise (a group node of ``softex noise``).

        Each noise after the first takes the previous one's value as a (zero) input: Cycles'
        SVM compiler evaluates independent branches side by side, and four octaves of ~160
        nodes each would overflow its 255-slot stack; chained, they run one after another.
        """
        if not self.exact_noise:
            self.approximate.add("noise (Blender's)")
            return self.blender_noise(p)
        if self.token is not None:
            zero = self.math("SUBTRACT", self.token, self.token)  # 0 for the finite noise values
            p = self.vmath("ADD", p, zero)
        n = self.node("ShaderNodeGroup")
        n.node_tree = noise_group()
        self.feed(n.inputs["Vector"], p)
        self.token = n.outputs["Value"]
        return self.token

    def blender_noise(self, p: Any) -> Any:
        """An approximation: ``2·Fac − 1`` of one octave of Blender's Noise Texture (a gradient
        noise too, about −1..1 and 0 on the lattice, but another hash and gradients)."""
        n = self.node("ShaderNodeTexNoise", noise_dimensions="3D", normalize=True)
        if hasattr(n, "noise_type"):
            n.noise_type = "FBM"
        self.feed(n.inputs["Vector"], p)
        n.inputs["Scale"].default_value = 1.0
        n.inputs["Detail"].default_value = 0.0
        n.inputs["Distortion"].default_value = 0.0
        return self.math("SUBTRACT", self.math("MULTIPLY", n.outputs[0], 2.0), 1.0)

    def fractal(self, p: Any, octaves: int, lacunarity: float, gain: float, turbulence: bool) -> Any:
        total, norm, amp, freq = None, 0.0, 1.0, 1.0
        for _ in range(octaves):
            v = self.noise(self.scale_vec(p, freq) if freq != 1.0 else p)
            if turbulence:
                v = self.math("ABSOLUTE", v)
            v = self.math("MULTIPLY", v, amp)
            total = v if total is None else self.math("ADD", total, v)
            norm += amp
            amp *= gain
            freq *= lacunarity
        return self.math("MULTIPLY", total, 1.0 / norm)

    def warp(self, node: dict, p: Any, kind: str) -> Any:
        amount = float(node.get("amount", 1.0 if kind == "marble" else 0.0))
        if amount == 0.0:
            return 0.0
        q = self.vmath("MULTIPLY", p, scale3(node.get("scale")))
        t = self.fractal(q, int(node.get("octaves", 4)), 2.0, 0.5, turbulence=True)
        return self.math("MULTIPLY", t, amount)

    def bands(self, t: Any, node: dict, colors: list) -> Any:
        """softex's ``bands``: slab ``k = floor(t/period)`` has ``colors[k mod n]``, blended
        linearly across ``width`` centred on each boundary."""
        period = float(node.get("period", 1.0))
        width = float(node.get("width", 0.0))
        u = self.math("DIVIDE", t, period)
        k = self.math("FLOOR", u)
        c = self.pick(k, colors)
        if width <= 0.0 or len(colors) == 1:
            return c
        x = self.math("MULTIPLY", self.math("SUBTRACT", u, k), period)  # position in the band
        below = self.math("SUBTRACT", 0.5, self.math("MULTIPLY", x, 1.0 / width), clamp=True)
        above = self.math(
            "SUBTRACT", 0.5, self.math("MULTIPLY", self.math("SUBTRACT", period, x), 1.0 / width), clamp=True
        )
        c = self.mix(c, self.pick(self.math("SUBTRACT", k, 1.0), colors), below)
        return self.mix(c, self.pick(self.math("ADD", k, 1.0), colors), above)

    def square(self, x: Any, size: float, width: float) -> Any:
        """``(−1)^floor(x/size)``, ramping linearly through 0 across ``width`` at each step."""
        u = self.math("DIVIDE", x, size)
        k = self.math("FLOOR", u)
        sign = self.math("SUBTRACT", 1.0, self.math("MULTIPLY", self.math("FLOORED_MODULO", k, 2.0), 2.0))
        if width <= 0.0:
            return sign
        r = self.math("MULTIPLY", self.math("SUBTRACT", u, k), size)
        e = self.math("MINIMUM", r, self.math("SUBTRACT", size, r))
        ramp = self.math("MINIMUM", self.math("MULTIPLY", e, 2.0 / width), 1.0)
        return self.math("MULTIPLY", sign, ramp)

    # -- the translation ------------------------------------------------------------------------

    def ref(self, r: Any, p: Any) -> Value:
        """A texture slot: a name, an inline node or a number, looked up at ``p``."""
        if isinstance(r, (int, float)) and not isinstance(r, bool):
            return Value(self, scal=float(r))
        if isinstance(r, str) and r.startswith("#") and r not in self.textures:
            return Value(self, col=color(r))  # the surface's default, `color = "#d9c7ab"`
        if isinstance(r, list) and len(r) == 3:
            return Value(self, col=color(r))
        if isinstance(r, str):
            if r not in self.textures:
                raise Unsupported(f"unknown texture {r!r}")
            key = (r, p.as_pointer() if hasattr(p, "as_pointer") else id(p))
            if key not in self.memo:
                self.memo[key] = self.build(self.textures[r], p)
            return self.memo[key]
        if isinstance(r, dict):
            return self.build(r, p)
        raise Unsupported(f"texture slot {r!r}")

    def build(self, node: dict, p: Any) -> Value:
        kind = node.get("type")
        self.used.add(str(kind))
        if kind in APPROXIMATE:
            self.approximate.add(kind)
        if kind == "solid":
            return Value(self, col=color(node.get("color", [0.5, 0.5, 0.5])))
        if kind == "constant":
            return Value(self, scal=float(node.get("value", 0.0)))
        if kind == "coordinate":
            d = direction(node, "f")
            q = self.vmath("MULTIPLY", p, scale3(node.get("scale")))
            return Value(self, scal=self.vmath("DOT_PRODUCT", q, d, out="Value"))
        if kind in ("stripes", "rings", "onion"):
            colors = [color(c) for c in node.get("colors", BLACK_WHITE)]
            if kind == "stripes":
                t = self.vmath("DOT_PRODUCT", p, direction(node, "f"), out="Value")
            elif kind == "rings":
                d = direction(node, "c")
                along = self.scale_vec(d, self.vmath("DOT_PRODUCT", p, d, out="Value"))
                t = self.vmath("LENGTH", self.vmath("SUBTRACT", p, along), out="Value")
                t = self.math("ADD", t, self.warp(node, p, "rings"))
            else:
                t = self.vmath("LENGTH", p, out="Value")
            return Value(self, col=self.bands(t, node, colors))
        if kind == "checks":
            size, width = float(node.get("size", 1.0)), float(node.get("width", 0.0))
            sep = self.node("ShaderNodeSeparateXYZ")
            self.feed(sep.inputs[0], p)
            s = self.math(
                "MULTIPLY",
                self.math("MULTIPLY", self.square(sep.outputs[0], size, width), self.square(sep.outputs[1], size, width)),
                self.square(sep.outputs[2], size, width),
            )
            c0, c1 = [color(c) for c in node.get("colors", BLACK_WHITE)]
            return Value(self, col=self.mix(c0, c1, self.math("SUBTRACT", 0.5, self.math("MULTIPLY", s, 0.5))))
        if kind == "marble":
            d = direction(node, "f")
            period = float(node.get("period", 1.0))
            t = self.math("ADD", self.vmath("DOT_PRODUCT", p, d, out="Value"), self.warp(node, p, "marble"))
            cosine = self.math("COSINE", self.math("MULTIPLY", t, 2.0 * math.pi / period))
            v = self.math("SUBTRACT", 0.5, self.math("MULTIPLY", cosine, 0.5))
            colors = [color(c) for c in node.get("colors", MARBLE_COLORS)]
            if len(colors) == 1:
                return Value(self, col=colors[0])
            n = len(colors) - 1
            return Value(self, col=self.ramp(v, [(i / n, c) for i, c in enumerate(colors)], "LINEAR"))
        if kind in ("noise", "fbm", "turbulence"):
            q = self.vmath("MULTIPLY", p, scale3(node.get("scale")))
            if kind == "noise":
                return Value(self, scal=self.noise(q))
            octaves = int(node.get("octaves", 4))
            lac, gain = float(node.get("lacunarity", 2.0)), float(node.get("gain", 0.5))
            return Value(self, scal=self.fractal(q, octaves, lac, gain, kind == "turbulence"))
        if kind == "granite":
            q = self.vmath("MULTIPLY", p, scale3(node.get("scale")))
            v = self.fractal(q, int(node.get("octaves", 4)), 2.0, 0.5, turbulence=False)
            colors = [color(c) for c in node.get("colors", GRANITE_COLORS)]
            n = len(colors)
            ths = node.get("thresholds") or [-0.25 + 0.5 * (i + 1) / n for i in range(n - 1)]
            width = float(node.get("width", 0.0))
            c: Any = colors[0]
            for th, nxt in zip(ths, colors[1:]):
                if width > 0.0:
                    w = self.math("ADD", self.math("DIVIDE", self.math("SUBTRACT", v, float(th)), width), 0.5, clamp=True)
                else:
                    w = self.math("GREATER_THAN", v, float(th) - 1e-12)
                c = self.mix(c, nxt, w)
            return Value(self, col=c)
        if kind == "cells":
            return self.cells(node, p)
        if kind == "ramp":
            s = self.ref(node.get("input", {"type": "coordinate", "axis": "f"}), p).scalar
            stops = [(float(t), color(c)) for t, c in node.get("stops", [[0, [0, 0, 0]], [1, [1, 1, 1]]])]
            lo, hi = stops[0][0], stops[-1][0]
            if hi <= lo:  # one step (or one stop): the first colour below, the last from it on
                return Value(self, col=self.mix(stops[0][1], stops[-1][1], self.math("GREATER_THAN", s, lo - 1e-12)))
            fac = self.math("MULTIPLY", self.math("SUBTRACT", s, lo), 1.0 / (hi - lo))
            return Value(self, col=self.ramp(fac, [((t - lo) / (hi - lo), c) for t, c in stops], "LINEAR"))
        if kind == "mix":
            if "a" not in node or "b" not in node:
                raise Unsupported("mix without a or b")
            a, b = self.ref(node["a"], p), self.ref(node["b"], p)
            w = self.clamp01(self.ref(node.get("by", 0.5), p).scalar)
            scal = self.math("ADD", a.scalar, self.math("MULTIPLY", w, self.math("SUBTRACT", b.scalar, a.scalar)))
            return Value(self, col=self.mix(a.color, b.color, w), scal=scal)
        if kind == "layers":
            col: Any = (0.0, 0.0, 0.0)
            scal: Any = 0.0
            for layer in node.get("stack", []):
                v = self.ref(layer["texture"], p)
                o = self.clamp01(self.ref(layer.get("opacity", 1.0), p).scalar)
                col = self.mix(col, v.color, o)
                scal = self.math("ADD", scal, self.math("MULTIPLY", o, self.math("SUBTRACT", v.scalar, scal)))
            return Value(self, col=col, scal=scal)
        if kind == "transform":
            m = self.node("ShaderNodeMapping", vector_type="POINT")
            self.feed(m.inputs["Vector"], p)
            m.inputs["Scale"].default_value = scale3(node.get("scale"))
            m.inputs["Rotation"].default_value = [math.radians(float(a)) for a in node.get("rotation", [0, 0, 0])]
            m.inputs["Location"].default_value = [float(a) for a in node.get("offset", [0, 0, 0])]
            return self.ref(node["texture"], m.outputs["Vector"])
        raise Unsupported(f"texture type {kind!r}")

    def cells(self, node: dict, p: Any) -> Value:
        q = self.vmath("MULTIPLY", p, scale3(node.get("scale")))
        jitter = float(node.get("jitter", 1.0))
        output = node.get("output", "id")

        def voronoi(feature: str) -> Any:
            v = self.node("ShaderNodeTexVoronoi", voronoi_dimensions="3D", feature=feature, distance="EUCLIDEAN")
            self.feed(v.inputs["Vector"], q)
            v.inputs["Scale"].default_value = 1.0
            v.inputs["Randomness"].default_value = jitter
            return v

        if output in ("f1", "f2"):
            return Value(self, scal=voronoi(output.upper()).outputs["Distance"])
        if output == "f2_minus_f1":
            return Value(
                self,
                scal=self.math("SUBTRACT", voronoi("F2").outputs["Distance"], voronoi("F1").outputs["Distance"]),
            )
        colors = [color(c) for c in node.get("colors", CELL_COLORS)]
        sep = self.node("ShaderNodeSeparateColor")
        self.feed(sep.inputs[0], voronoi("F1").outputs["Color"])
        stone = self.ramp(sep.outputs[0], [(i / len(colors), c) for i, c in enumerate(colors)], "CONSTANT")
        mortar = float(node.get("mortar", 0.0))
        if mortar <= 0.0:
            return Value(self, col=stone)
        # F2 − F1 is about twice the distance to the edge between the two cells.
        gap = self.math("MULTIPLY", voronoi("DISTANCE_TO_EDGE").outputs["Distance"], 2.0)
        width = float(node.get("width", 0.0))
        w = self.math("DIVIDE", self.math("SUBTRACT", gap, mortar), max(width, 1e-6), clamp=True)
        return Value(self, col=self.mix(color(node.get("mortar_color", MORTAR_COLOR)), stone, w))


def build_material(mat: Any, scene_dict: dict, vertex_colors: str | None, exact_noise: bool = True) -> dict:
    """Fill ``mat``'s node tree: the surface colour texture (and Blinn bumps) from ``fhc``.

    With ``exact_noise`` the noise family is Perlin's improved noise (the ``softex noise``
    group); without, Blender's Noise Texture (approximate, far fewer nodes to compile). A bump
    height always uses Blender's noise: the Bump node evaluates its height three times side by
    side, which Cycles' shader stack cannot hold for the exact noise's octaves.

    Returns what was built: ``{"mode": "nodes" | "vertex colours", "types": [...],
    "approximate": [...], "reason": str}``.
    """
    if bpy.app.version < (5, 0, 0):  # node trees are always on from 5.0 (use_nodes deprecated)
        mat.use_nodes = True
    tree = mat.node_tree
    tree.nodes.clear()
    out = tree.nodes.new("ShaderNodeOutputMaterial")
    out.location = (400.0, 0.0)
    bsdf = tree.nodes.new("ShaderNodeBsdfPrincipled")
    bsdf.location = (100.0, 0.0)
    tree.links.new(bsdf.outputs["BSDF"], out.inputs["Surface"])
    surface = scene_dict.get("surface", {}) or {}
    # Phong/Blinn shininess n ~ GGX alpha = sqrt(2 / (n + 2)); Blender's roughness is sqrt(alpha).
    shininess = float(surface.get("shininess", 40.0))
    bsdf.inputs["Roughness"].default_value = math.sqrt(math.sqrt(2.0 / (shininess + 2.0)))
    bsdf.inputs["Specular IOR Level"].default_value = min(1.0, float(surface.get("specular", 0.35)) / 0.7)

    g = Graph(tree, scene_dict.get("textures", {}) or {}, exact_noise)
    attr = tree.nodes.new("ShaderNodeAttribute")
    attr.attribute_type = "GEOMETRY"
    attr.attribute_name = "fhc"
    attr.location = (-900.0, 0.0)
    attr.label = "softex <f,h,c>"
    p = attr.outputs["Vector"]
    info: dict = {"mode": "nodes", "types": [], "approximate": [], "reason": ""}
    try:
        if surface.get("blend", "coordinates") != "coordinates":
            raise Unsupported('blend = "colours" (each key its own texture)')
        if surface.get("texture_at", "pixel") == "vertex":
            raise Unsupported('texture_at = "vertex"')
        value = g.ref(surface.get("color", SURFACE_COLOR), p)
        col = value.color
        g.feed(bsdf.inputs["Base Color"], col)
        bump = surface.get("bump")
        if isinstance(bump, dict) and "texture" in bump:
            b = tree.nodes.new("ShaderNodeBump")
            b.location = (-150.0, -300.0)
            gb = Graph(tree, g.textures, exact_noise=False)
            g.feed(b.inputs["Height"], gb.ref(bump["texture"], p).scalar)
            g.used |= gb.used
            g.approximate |= {f"bump: {k}" for k in gb.approximate}
            b.inputs["Strength"].default_value = 1.0
            b.inputs["Distance"].default_value = float(bump.get("strength", 1.0))
            tree.links.new(b.outputs["Normal"], bsdf.inputs["Normal"])
    except Unsupported as e:
        # Start again: the exact per-vertex colours softex computed, interpolated.
        for n in list(tree.nodes):
            if n not in (out, bsdf, attr):
                tree.nodes.remove(n)
        info = {"mode": "vertex colours", "types": [], "approximate": [], "reason": str(e)}
        if vertex_colors:
            vc = tree.nodes.new("ShaderNodeVertexColor")
            vc.layer_name = vertex_colors
            vc.location = (-300.0, 0.0)
            tree.links.new(vc.outputs["Color"], bsdf.inputs["Base Color"])
        return info
    info["types"] = sorted(g.used)
    info["approximate"] = sorted(g.approximate)
    return info


# Ken Perlin's permutation (docs/textures.md, "Noise, exactly").
PERMUTATION = [151,160,137,91,90,15,131,13,201,95,96,53,194,233,7,225,140,36,103,30,69,142,8,99,37,240,21,10,23,
    190,6,148,247,120,234,75,0,26,197,62,94,252,219,203,117,35,11,32,57,177,33,88,237,149,56,87,174,20,125,136,171,
    168,68,175,74,165,71,134,139,48,27,166,77,146,158,231,83,111,229,122,60,211,133,230,220,105,92,41,55,46,245,40,
    244,102,143,54,65,25,63,161,1,216,80,73,209,76,132,187,208,89,18,169,200,196,135,130,116,188,159,86,164,100,109,
    198,173,186,3,64,52,217,226,250,124,123,5,202,38,147,118,126,255,82,85,212,207,206,59,227,47,16,58,17,182,189,28,
    42,223,183,170,213,119,248,152,2,44,154,163,70,221,153,101,155,167,43,172,9,129,22,39,253,19,98,108,110,79,113,
    224,232,178,185,112,104,218,246,97,228,251,34,242,193,238,210,144,12,191,179,162,241,81,51,145,235,249,14,239,
    107,49,192,214,31,181,199,106,157,184,84,204,176,115,121,50,45,127,4,150,254,138,236,205,93,222,114,67,29,24,72,
    243,141,128,195,78,66,215,61,156,180]  # fmt: skip
NOISE_GROUP = "softex noise"
NOISE_TABLE = "softex noise table"


def gradient(h: int) -> tuple[int, int, int]:
    """Perlin's ``grad(hash, x, y, z)`` as the vector ``g`` with ``grad = g · (x, y, z)``."""
    h &= 15
    g = [0, 0, 0]
    g[0 if h < 8 else 1] += -1 if h & 1 else 1
    g[1 if h < 4 else (0 if h in (12, 14) else 2)] += -1 if h & 2 else 1
    return (g[0], g[1], g[2])


def noise_table() -> Any:
    """A 256×2 image: row 0 holds ``perm[i]/255``, row 1 the gradient of hash ``perm[i]`` as
    ``(g + 1)/2`` — values that 8 bits hold exactly (the nodes round them back), packed into
    the .blend."""
    img = bpy.data.images.get(NOISE_TABLE)
    if img is not None:
        return img
    img = bpy.data.images.new(NOISE_TABLE, 256, 2, alpha=False, float_buffer=False)
    img.colorspace_settings.name = "Non-Color"
    px = []
    for v in PERMUTATION:
        px += [v / 255.0, v / 255.0, v / 255.0, 1.0]
    for v in PERMUTATION:
        px += [(g + 1) / 2.0 for g in gradient(v)] + [1.0]
    img.pixels.foreach_set(px)
    img.pack()
    return img


def noise_group() -> Any:
    """The node group ``softex noise``: Vector in, Perlin's improved noise out, following his
    reference implementation step by step (in Blender's float32). The permutation and the
    gradients are looked up in :func:`noise_table` (closest texel, repeating: ``p[i & 255]``)."""
    tree = bpy.data.node_groups.get(NOISE_GROUP)
    if tree is not None:
        images = [n.image for n in tree.nodes if n.bl_idname == "ShaderNodeTexImage"]
        if images and all(im is not None and im.name == NOISE_TABLE for im in images):
            return tree
        tree.name = NOISE_GROUP + " (stale)"  # its table was removed: build a new one
    tree = bpy.data.node_groups.new(NOISE_GROUP, "ShaderNodeTree")
    tree.interface.new_socket(name="Vector", in_out="INPUT", socket_type="NodeSocketVector")
    tree.interface.new_socket(name="Value", in_out="OUTPUT", socket_type="NodeSocketFloat")
    g = Graph(tree, {})
    gin, gout = g.node("NodeGroupInput"), g.node("NodeGroupOutput")
    table = noise_table()
    sep = g.node("ShaderNodeSeparateXYZ")
    g.feed(sep.inputs[0], gin.outputs["Vector"])
    cell, frac, fade = [], [], []
    for i in range(3):
        fl = g.math("FLOOR", sep.outputs[i])
        cell.append(g.math("FLOORED_MODULO", fl, 256.0))  # (int) floor(x) & 255
        t = g.math("SUBTRACT", sep.outputs[i], fl)
        frac.append(t)
        # t³ (t (6t − 15) + 10)
        inner = g.math3("MULTIPLY_ADD", g.math3("MULTIPLY_ADD", t, 6.0, -15.0), t, 10.0)
        fade.append(g.math("MULTIPLY", g.math("MULTIPLY", g.math("MULTIPLY", t, t), t), inner))

    def texel(i: Any, row: float) -> Any:
        n = g.node("ShaderNodeTexImage", interpolation="Closest", extension="REPEAT")
        n.image = table
        uv = g.node("ShaderNodeCombineXYZ")
        g.feed(uv.inputs[0], g.math3("MULTIPLY_ADD", i, 1.0 / 256.0, 0.5 / 256.0))
        uv.inputs[1].default_value = row
        g.feed(n.inputs["Vector"], uv.outputs[0])
        return n.outputs["Color"]

    def perm(i: Any) -> Any:  # p[i]
        rgb = g.node("ShaderNodeSeparateColor")
        g.feed(rgb.inputs[0], texel(i, 0.25))
        return g.math("ROUND", g.math("MULTIPLY", rgb.outputs[0], 255.0))

    def grad(i: Any, dx: float, dy: float, dz: float) -> Any:  # grad(p[i], x − dx, y − dy, z − dz)
        gv = g.vmath("MULTIPLY_ADD", texel(i, 0.75), (2.0, 2.0, 2.0), out="Vector")
        n = gv.node
        g.feed(n.inputs[2], (-0.5, -0.5, -0.5))
        snap = g.node("ShaderNodeVectorMath", operation="SNAP")  # floor(c·2 − 1 + ½): round
        g.feed(snap.inputs[0], gv)
        snap.inputs[1].default_value = (1.0, 1.0, 1.0)
        q = g.node("ShaderNodeCombineXYZ")
        for k, d in enumerate((dx, dy, dz)):
            g.feed(q.inputs[k], g.math("SUBTRACT", frac[k], d) if d else frac[k])
        return g.vmath("DOT_PRODUCT", snap.outputs["Vector"], q.outputs[0], out="Value")

    def lerp(t: Any, a: Any, b: Any) -> Any:  # a + t (b − a)
        return g.math3("MULTIPLY_ADD", t, g.math("SUBTRACT", b, a), a)

    X, Y, Z = cell
    a = g.math("ADD", perm(X), Y)
    aa, ab = g.math("ADD", perm(a), Z), g.math("ADD", perm(g.math("ADD", a, 1.0)), Z)
    b = g.math("ADD", perm(g.math("ADD", X, 1.0)), Y)
    ba, bb = g.math("ADD", perm(b), Z), g.math("ADD", perm(g.math("ADD", b, 1.0)), Z)
    u, v, w = fade

    def plus1(i: Any) -> Any:
        return g.math("ADD", i, 1.0)

    value = lerp(
        w,
        lerp(v, lerp(u, grad(aa, 0, 0, 0), grad(ba, 1, 0, 0)), lerp(u, grad(ab, 0, 1, 0), grad(bb, 1, 1, 0))),
        lerp(
            v,
            lerp(u, grad(plus1(aa), 0, 0, 1), grad(plus1(ba), 1, 0, 1)),
            lerp(u, grad(plus1(ab), 0, 1, 1), grad(plus1(bb), 1, 1, 1)),
        ),
    )
    g.feed(gout.inputs["Value"], value)
    return tree
