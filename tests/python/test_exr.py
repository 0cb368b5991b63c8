"""`softex render --aov`'s OpenEXR read by the `OpenEXR` package (the Academy Software
Foundation's bindings, an independent reader): one part without a part name, the channels
compositors group into passes, premultiplied RGBA and a finite Z (docs/compositing.md). The
same file in Blender's compositor: tests/blender/test_compositor.py."""

import shutil
import subprocess

import numpy as np
import OpenEXR
import pytest

from conftest import EXAMPLES

CHANNELS = {"R", "G", "B", "A", "fhc.X", "fhc.Y", "fhc.Z", "N.X", "N.Y", "N.Z", "Z"}
BACKGROUND_DEPTH = np.float32(1e10)


def srgb_to_linear(byte):
    s = byte / 255
    return s / 12.92 if s <= 0.04045 else ((s + 0.055) / 1.055) ** 2.4


def read(path):
    with OpenEXR.File(str(path), separate_channels=True) as f:
        # (Copies: the bindings empty the header when the file closes.)
        parts = [(dict(p.header), {n: np.array(c.pixels) for n, c in p.channels.items()}) for p in f.parts]
    return parts


def render(softex, scene_text, tmp_path, name, *extra):
    scene = tmp_path / f"{name}.toml"
    scene.write_text(scene_text)
    png = tmp_path / f"{name}.png"
    softex.run("render", scene, "-o", png, "--size", "80x60", "--aov", *extra)
    return png, png.with_suffix(".exr")


@pytest.fixture(scope="module")
def fig3(softex, tmp_path_factory):
    return render(softex, (EXAMPLES / "fig3-merging-slices.toml").read_text(), tmp_path_factory.mktemp("exr"), "fig3")


def test_one_part_without_a_name_and_the_pinned_channels(fig3):
    parts = read(fig3[1])
    assert len(parts) == 1
    header, channels = parts[0]
    assert "name" not in header, header.get("name")
    assert header["type"] == OpenEXR.scanlineimage and "tiles" not in header
    assert header["compression"] == OpenEXR.ZIP_COMPRESSION
    assert set(channels) == CHANNELS
    assert all(c.dtype == np.float32 and c.shape == (60, 80) for c in channels.values())
    assert header["software"] == "softex" and "premultiplied" in header["comments"]


def test_premultiplied_rgb_and_finite_depth(fig3):
    _, c = read(fig3[1])[0]
    a = c["A"]
    empty, full = a == 0, a == 1
    assert empty.mean() > 0.3 and full.mean() > 0.02 and ((a > 0) & (a < 1)).any()
    for k in "RGB":
        assert (c[k][empty] == 0).all(), f"{k} = 0 where A = 0"
        assert (c[k] >= 0).all()
    assert np.isfinite(c["Z"]).all()
    assert (c["Z"][empty] == BACKGROUND_DEPTH).all()
    assert (c["Z"][~empty] < 100).all()  # the droplets are about 10 units from the camera
    for k in ("fhc.X", "fhc.Y", "fhc.Z", "N.X", "N.Y", "N.Z"):
        assert (c[k][empty] == 0).all(), k
    n = np.stack([c["N.X"], c["N.Y"], c["N.Z"]], axis=-1)[~empty]
    assert np.allclose(np.linalg.norm(n, axis=-1), 1, atol=1e-4)


def test_the_beauty_over_its_background_is_the_png(softex, fig3):
    """Straight colour back from premultiplied, RGB + (1 − A)·background, is the PNG's colour
    (8-bit sRGB); the background is the scene file's (the default, #1d2330)."""
    from PIL import Image

    assert "background" not in (EXAMPLES / "fig3-merging-slices.toml").read_text()
    png = np.asarray(Image.open(fig3[0]).convert("RGB")).astype(int)
    _, c = read(fig3[1])[0]
    bg = [srgb_to_linear(b) for b in (0x1D, 0x23, 0x30)]
    for k, name in enumerate("RGB"):
        straight = np.clip(c[name].astype(np.float64) + (1 - c["A"]) * bg[k], 0, 1)
        s = np.where(straight <= 0.0031308, straight * 12.92, 1.055 * straight ** (1 / 2.4) - 0.055)
        # softex rounds the float32 pixel; this is its float64 reconstruction: the same byte but
        # where the two straddle a rounding boundary.
        diff = np.abs(np.floor(s * 255 + 0.5).astype(int) - png[..., k])
        assert diff.max() <= 1 and (diff == 0).mean() > 0.99, name


def test_the_background_does_not_reach_the_premultiplied_colour(softex, fig3, tmp_path):
    """The same scene on a different background: A, the AOVs and (to float rounding) the
    premultiplied RGB are the same; only the straight PNG changes."""
    scene = (EXAMPLES / "fig3-merging-slices.toml").read_text()
    _, grey = render(softex, 'background = "#808080"\n' + scene, tmp_path, "grey")
    _, a = read(fig3[1])[0]
    _, b = read(grey)[0]
    for k in CHANNELS - {"R", "G", "B"}:
        np.testing.assert_array_equal(a[k], b[k], err_msg=k)
    for k in "RGB":
        assert np.abs(a[k] - b[k]).max() < 1e-6, k


def _oiiotool():
    exe = shutil.which("oiiotool")
    assert exe, "oiiotool (OpenImageIO) is not on PATH: run `bash scripts/setup-test-tools.sh` (apt openimageio-tools)"
    return exe


def test_openimageio_reads_one_subimage_with_the_pinned_channels(fig3):
    """OpenImageIO (`oiiotool --info -v`, what compositors such as Nuke's and Blender's readers
    build on): one subimage, the eleven channels, float, and the premultiplied note."""
    out = subprocess.run([_oiiotool(), "--info", "-v", str(fig3[1])], capture_output=True, text=True, check=True).stdout
    assert "80 x   60, 11 channel, float openexr" in out, out
    listed = next(line for line in out.splitlines() if "channel list:" in line).split(":", 1)[1]
    assert {c.strip() for c in listed.split(",")} == CHANNELS, out
    assert 'oiio:subimages: 1' in out and "RGBA premultiplied" in out, out


def test_openimageio_resizing_keeps_depth_finite(fig3, tmp_path):
    """A filtered resize mixes background and surface depths: with a finite background Z (not
    +inf) no NaN or inf comes out (`oiiotool --stats`)."""
    small = tmp_path / "small.exr"
    subprocess.run([_oiiotool(), str(fig3[1]), "--resize", "40x30", "--ch", "Z", "-o", str(small)], check=True)
    stats = subprocess.run([_oiiotool(), "--stats", str(small)], capture_output=True, text=True, check=True).stdout
    assert "NanCount: 0" in stats and "InfCount: 0" in stats and "FiniteCount: 1200" in stats, stats
