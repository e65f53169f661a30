"""The interactive 3D view in a real headless browser: it renders, the colour choice and the threshold change the
picture, it works without WebGL (canvas fallback), at 108,000 particles, and from the command line; every particle
fits the canvas from any angle, and the box and the axes are drawn."""

import re
import subprocess

import numpy as np
import pytest

from conftest import chromium
from densesusp.analysis.frame import Frame
from densesusp.analysis.testing import triangular_layers, write_gsd
from densesusp.plots.view import frame_fields, write_view, write_view_html

FLAGS = ["--headless", "--no-sandbox", "--disable-gpu", "--disable-background-networking",
         "--disable-component-update", "--disable-sync", "--no-first-run", "--window-size=900,900"]


def _browser(tmp_path, page, hash_, *args, budget=5000):
    profile = tmp_path / f"profile{len(list(tmp_path.glob('profile*')))}"  # a fresh profile each launch
    cmd = [chromium(), *FLAGS, f"--user-data-dir={profile}", f"--virtual-time-budget={budget}", *args,
           page.resolve().as_uri() + "#" + hash_]
    return subprocess.run(cmd, capture_output=True, text=True, timeout=180, cwd=tmp_path)


def _rendered(tmp_path, page, hash_, budget=5000):
    dom = _browser(tmp_path, page, hash_, "--dump-dom", budget=budget).stdout
    m = re.search(r'data-rendered="(\w+):(\d+)"', dom)
    assert m, "the view's script did not draw"
    return m.group(1), int(m.group(2))


def _screenshot(tmp_path, page, hash_):
    from matplotlib.image import imread

    out = tmp_path / f"shot{len(list(tmp_path.glob('shot*.png')))}.png"
    _browser(tmp_path, page, hash_, f"--screenshot={out}")
    img = imread(out)[..., :3]
    return img[110:780, 20:880]  # the canvas area, below the controls


def _frame():
    rng = np.random.default_rng(5)
    pos, lengths = triangular_layers(12, 14, 9)
    pos = pos + rng.normal(scale=0.08, size=pos.shape)
    stress = rng.normal(0, 3000, (len(pos), 9))
    stress[:, 2] = 1000 * pos[:, 2]  # σ_xz grows with height: a picture unlike the ψ6 one
    return Frame.from_arrays(pos, lengths, strain=0.7, stress=stress)


@pytest.fixture(scope="module")
def page(tmp_path_factory):
    frame = _frame()
    fields, pairs = frame_fields(frame)
    assert set(fields) == {"psi6", "psi4", "local_phi", "sigma_xz", "contacts"}
    return write_view_html(tmp_path_factory.mktemp("view") / "view.html", frame.positions, frame.box, fields, pairs)


@pytest.mark.parametrize("renderer", ["", "&renderer=canvas"])
def test_the_colour_choice_changes_the_picture(tmp_path, page, renderer):
    a = _screenshot(tmp_path, page, "color=psi6" + renderer)
    b = _screenshot(tmp_path, page, "color=sigma_xz" + renderer)
    for img in (a, b):
        drawn = np.any(np.abs(img - 1.0) > 0.05, axis=-1)  # not white
        assert drawn.mean() > 0.1, "blank view"
        assert img[drawn].std() > 0.05  # coloured, not one flat tone
    changed = np.any(np.abs(a - b) > 0.1, axis=-1).mean()
    assert changed > 0.05, f"the colouring changed only {changed:.1%} of the pixels"


def test_threshold_keeps_the_top_particles(tmp_path, page):
    n = len(_frame().positions)
    kind, shown = _rendered(tmp_path, page, "color=sigma_xz")
    assert kind == "webgl" and shown == n
    kind, shown = _rendered(tmp_path, page, "color=sigma_xz&threshold=0.99&network=1&renderer=canvas")
    assert kind == "canvas" and shown == pytest.approx(0.01 * n, abs=2)


def test_view_is_usable_at_108000_particles(tmp_path):
    from densesusp.box import LeesEdwardsBox

    n = 108000
    rng = np.random.default_rng(0)
    box = LeesEdwardsBox(*([(n * np.pi / 6 / 0.54) ** (1 / 3)] * 3), strain=0.3)
    pos = rng.uniform(0, box.lx, (n, 3))
    fields = {k: rng.uniform(size=n) for k in ("psi6", "psi4", "local_phi", "sigma_xz", "contacts")}
    page = write_view_html(tmp_path / "big.html", pos, box, fields)
    assert page.stat().st_size < 8e6  # float32, base64: ≈ 4.6 MB
    for hash_ in ("color=local_phi", "color=local_phi&renderer=canvas"):
        kind, shown = _rendered(tmp_path, page, hash_, budget=20000)
        assert shown == n


def test_view_command(tmp_path, capsys):
    from densesusp.cli import main

    run = tmp_path / "run"
    run.mkdir()
    frames = [_frame(), _frame()]
    frames[1].step = 100
    write_gsd(run / "trajectory.gsd", frames)
    assert main(["view", str(run), "--frame", "0"]) == 0
    page = run / "view.html"
    assert str(page) in capsys.readouterr().out
    text = page.read_text()
    assert "frame 0 of 2" in text and "http" not in text.replace("http-equiv", "")  # nothing fetched
    with pytest.raises(Exception, match=r"--frame 5: .* has 2 frame\(s\)"):
        write_view(run, frame=5)


@pytest.mark.parametrize("angles", ["", "&yaw=0.8&pitch=-1.4", "&yaw=2.4&pitch=1.5&renderer=canvas"])
def test_every_particle_fits_the_view_with_the_box_and_axes(tmp_path, page, angles):
    """No sphere is cut off at the canvas's edges, from any angle, and the box and the axes are drawn."""
    dom = _browser(tmp_path, page, "color=psi6" + angles, "--dump-dom").stdout
    m = re.search(r'data-extent="([^"]+)"', dom)
    assert m, "the view did not report its extent"
    x0, x1, y0, y1, w, h = map(float, m.group(1).split(","))
    assert 0 <= x0 < x1 <= w and 0 <= y0 < y1 <= h, m.group(1)
    assert max((x1 - x0) / w, (y1 - y0) / h) > 0.35  # fitted, not a speck in the middle
    assert 'data-box="12:3"' in dom


def test_the_axes_are_drawn_in_their_colours(tmp_path, page):
    img = _screenshot(tmp_path, page, "color=psi6")
    for rgb in ((0.839, 0.153, 0.157), (0.173, 0.627, 0.173)):  # x flow red, y vorticity green
        near = np.all(np.abs(img - np.asarray(rgb)) < 0.06, axis=-1).sum()
        assert near > 30, f"no axis of colour {rgb}"
