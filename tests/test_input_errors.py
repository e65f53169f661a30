"""Bad input a user can give is an InputError with one line naming the parameter, its value and what is allowed,
never a bare ValueError (issue 29): a representative set across the box, the state, the analyses, the rheometer and
the CLI (an xy-tilted GSD given to ``densesusp analyze`` exits 2 with that line, not 70, "a bug")."""

import gsd.hoomd
import numpy as np
import pytest

from densesusp import cli
from densesusp.analysis.bond_order import LayerBondOrder
from densesusp.analysis.domains import LayerDomains
from densesusp.analysis.neighbors import layer_mate_counts
from densesusp.analysis.rheometer import oscillatory_moduli
from densesusp.analysis.stress import StressLocalisation
from densesusp.analysis.structure_factor import StructureFactor
from densesusp.box import LeesEdwardsBox
from densesusp.errors import InputError
from densesusp.shear import StressControl
from densesusp.state import State, fcc_lattice_state


def one_line(exc_info) -> str:
    text = str(exc_info.value)
    assert "\n" not in text and text, text
    return text


@pytest.mark.parametrize("make, says", [
    (lambda: LeesEdwardsBox.from_gsd([4, 4, 4, 0.5, 0, 0]), "xy = 0.5, yz = 0.0 is not allowed"),
    (lambda: LeesEdwardsBox.from_gsd([4, -1, 4, 0, 0, 0]), "lengths 4.0, -1.0, 4.0"),
    (lambda: StructureFactor(k_min=9, k_max=5), "k_min = 9, k_max = 5 is not allowed: 0 < k_min < k_max"),
    (lambda: LayerBondOrder(mode="far"), "mode = 'far' is not allowed: 'nearest' or 'cutoff'"),
    (lambda: LayerBondOrder(layer_tolerance=0), "layer_tolerance = 0 is not allowed: a number > 0"),
    (lambda: LayerDomains(min_size=0), "min_size = 0 is not allowed: an integer >= 1"),
    (lambda: StressLocalisation(quantile=1.5), "quantile = 1.5 is not allowed: a number in (0, 1)"),
    (lambda: StressControl(stress=-1, rate=1), "stress = -1, rate = 1, response_time = 0.05, every = 1 is not"),
    (lambda: oscillatory_moduli([0, 1, 2], [0, 0, 0], [0, 0, 0], frequency=0), "frequency = 0 is not allowed"),
    (lambda: State(np.zeros((4, 3)), np.zeros((3, 3)), np.zeros((4, 3)), LeesEdwardsBox(4, 4, 4)),
     "state.velocities has shape (3, 3), which is not allowed: (4, 3)"),
])
def test_user_input_is_an_input_error_with_one_line(make, says):
    with pytest.raises(InputError) as info:
        make()
    assert says in one_line(info)
    assert isinstance(info.value, ValueError)  # code written against ValueError keeps working


def test_an_analysis_cutoff_beyond_the_box_is_an_input_error():
    st = fcc_lattice_state(108, 0.5, 1)
    with pytest.raises(InputError) as info:
        layer_mate_counts(st.positions[:, 2], st.box.lz, 0.6 * st.box.lz)
    assert "is not allowed: at most Lz/2" in one_line(info)


def test_analyze_of_an_xy_tilted_gsd_is_refused_in_one_line(tmp_path, capsys):
    frame = gsd.hoomd.Frame()
    frame.particles.N = 4
    frame.particles.position = np.random.default_rng(0).uniform(-1, 1, (4, 3)).astype(np.float32)
    frame.configuration.box = [4, 4, 4, 0.3, 0, 0]
    with gsd.hoomd.open(str(tmp_path / "tilted.gsd"), "w") as f:
        f.append(frame)
    rc = cli.main(["analyze", str(tmp_path / "tilted.gsd"), "--out", str(tmp_path / "a")])
    err = capsys.readouterr().err.strip()
    assert rc == cli.EXIT_ERROR and len(err.splitlines()) == 1 and "Traceback" not in err, err
    assert "xy=0.3" in err.replace(" ", "") and "only an xz tilt" in err
