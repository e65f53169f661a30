import numpy as np
import pytest

from densesusp.box import LeesEdwardsBox


def test_tilt_factor_wraps_strain_and_keeps_it():
    box = LeesEdwardsBox(10.0, 10.0, 10.0, strain=0.7)
    assert box.tilt_factor == pytest.approx(-0.3)
    assert box.lammps_tilt == pytest.approx(-3.0)
    assert box.strain == 0.7
    assert LeesEdwardsBox(10.0, 10.0, 10.0, 0.5).tilt_factor == pytest.approx(-0.5)  # [-1/2, 1/2)
    # non-cubic: the shift (γ Lz) wraps modulo Lx
    b = LeesEdwardsBox(20.0, 10.0, 10.0, strain=1.5)
    assert b.shift == pytest.approx(-5.0)


def test_minimum_image_across_sheared_boundary():
    box = LeesEdwardsBox(10.0, 10.0, 10.0, strain=0.2)  # image at z+Lz shifted by +2 in x
    ri = np.array([5.0, 5.0, 9.8])
    rj = np.array([6.9, 5.0, 0.2])
    d = box.minimum_image((rj - ri)[None].copy())[0]
    # rj's image above the top face sits at (6.9 + shift, 5, 10.2) = (8.9, 5, 10.2)
    np.testing.assert_allclose(d, [3.9, 0.0, 0.4], atol=1e-12)
    dv = np.zeros((1, 3))
    box.minimum_image((rj - ri)[None].copy(), dv, shear_rate=1.0)
    assert dv[0, 0] == pytest.approx(10.0)  # the image moves with +γ̇ Lz


def test_wrap_applies_velocity_jump():
    box = LeesEdwardsBox(10.0, 10.0, 10.0, strain=0.3)
    pos = np.array([[1.0, 2.0, 10.5]])
    vel = np.array([[10.5, 0.0, 0.0]])
    box.wrap(pos, vel, shear_rate=1.0)
    np.testing.assert_allclose(pos, [[1.0 - 3.0 + 10.0, 2.0, 0.5]])
    np.testing.assert_allclose(vel, [[0.5, 0.0, 0.0]])  # affine velocity at the new z


@pytest.mark.parametrize("strain", [0.0, 0.3, -0.45, 0.5, 1.7, 12.25])
def test_gsd_position_round_trip(strain):
    rng = np.random.default_rng(1)
    box = LeesEdwardsBox(8.0, 9.0, 10.0, strain)
    pos = rng.uniform(0, 1, (200, 3)) * box.lengths
    g = box.to_gsd_positions(pos)
    # inside the tilted cell: fractional coordinates in [-1/2, 1/2)
    sz = g[:, 2] / box.lz
    sx = (g[:, 0] - box.tilt_factor * g[:, 2]) / box.lx
    assert np.all(np.abs(sz) <= 0.5) and np.all(np.abs(sx) <= 0.5 + 1e-12)
    back = box.from_gsd_positions(g)
    d = box.minimum_image(back - pos)
    np.testing.assert_allclose(d, 0.0, atol=1e-9)


def test_from_gsd_checks_strain_against_tilt():
    box = LeesEdwardsBox(10.0, 10.0, 10.0, 2.3)
    assert LeesEdwardsBox.from_gsd(box.gsd_box(), 2.3).strain == 2.3
    with pytest.raises(ValueError, match="tilt factor"):
        LeesEdwardsBox.from_gsd(box.gsd_box(), 2.1)
    with pytest.raises(ValueError, match="xz tilt"):
        LeesEdwardsBox.from_gsd([10, 10, 10, 0.1, 0, 0])
