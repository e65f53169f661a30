"""The spanning-forest preconditioner of the implicit step (engines/native/forest.py): the forest, its exact
elimination, and fewer CG iterations than 6×6 block Jacobi on a dense lubricated system."""

import numpy as np
import pytest

from conftest import base_config, dense_state
from densesusp.engines.native import ForceSettings, NativeEngine


def engine_on(n, phi, dt, preconditioner="forest", seed=5):
    st = dense_state(n, phi, seed=seed, rate=0.0)
    cfg = base_config(system__n_particles=n, system__volume_fraction=phi, shear__rate=1.0, run__integrator="implicit",
                      run__timestep=dt, run__steps=1, run__implicit__dt_max=max(dt, 1e-3),
                      run__implicit__cg_preconditioner=preconditioner)
    eng = NativeEngine(cfg, threads=1, kT=0.0, rate=0.0, settings=ForceSettings(brownian=False, repulsion=False))
    eng.start(st)
    eng.integrator.prepare(st)
    return st, eng


@pytest.fixture(scope="module")
def factored():
    """N = 300 at φ = 0.55, the forest built and factored (one solve), its trees capped at 8 particles."""
    st, eng = engine_on(300, 0.55, 1e-3)
    res = eng.integrator.resistance
    res.cap = 8
    rhs = np.random.default_rng(2).normal(size=(st.n, 6))
    res.solve(rhs, np.zeros((st.n, 6)))
    return st, eng, res


def test_the_forest_is_a_capped_spanning_forest_of_lubricated_pairs(factored):
    st, eng, res = factored
    f = res._forest
    nt, start, nodes, up, up_q = f["nt"], f["tree_start"], f["nodes"], f["up"], f["up_q"]
    assert sorted(nodes) == list(range(st.n))  # every particle in exactly one tree
    m = res.n_lubricated
    rows = np.repeat(np.arange(st.n), np.diff(res.cstart))
    for t in range(nt):
        members = nodes[start[t]:start[t + 1]]
        assert 1 <= len(members) <= res.cap
        assert up[members[0]] == -1 and members[0] == members.min()  # rooted at its smallest particle
        for v in members[1:]:  # each other member hangs on an earlier member by a lubricated pair between them
            q = up_q[v]
            assert 0 <= q < m and {rows[q], res.cj[q]} == {v, up[v]}
            assert up[v] in members[:list(members).index(v)]
    # the strongest pair of the table is an edge (the greedy pass starts there)
    q = int(np.argmax(res.cres[:m, 0]))
    i, j = rows[q], res.cj[q]
    assert up[i] == j or up[j] == i


def test_the_elimination_solves_the_forest_matrix_exactly(factored):
    """P = diagonal blocks of A + (−a_sq n nᵀ) on the translations of each forest edge: apply(P r) = r."""
    from densesusp.engines.native import forest

    st, eng, res = factored
    f = res._forest
    n = st.n
    p = np.zeros((6 * n, 6 * n))
    for i in range(n):
        p[6 * i:6 * i + 6, 6 * i:6 * i + 6] = res.blocks[i]
    for v in range(n):
        q = f["up_q"][v]
        if q >= 0:
            w = f["up"][v]
            nn = np.outer(res.cn[q], res.cn[q])
            p[6 * v:6 * v + 3, 6 * w:6 * w + 3] = -res.cres[q, 0] * nn
            p[6 * w:6 * w + 3, 6 * v:6 * v + 3] = -res.cres[q, 0] * nn
    assert np.all(np.linalg.eigvalsh(p) > 0)  # SPD
    r = np.random.default_rng(4).normal(size=(n, 6))
    z = np.zeros((n, 6))
    rz = forest.apply(f["nt"], f["tree_start"], f["nodes"], f["upk"], f["chol"], f["g"], f["ea"], f["en"], r, f["y"],
                      z)
    exact = np.linalg.solve(p, r.ravel()).reshape(n, 6)
    np.testing.assert_allclose(z, exact, rtol=0, atol=1e-12 * np.abs(exact).max())
    assert rz == pytest.approx(np.vdot(r, exact), rel=1e-12)


@pytest.mark.parametrize("dt", [5e-4, 2e-3])
def test_fewer_iterations_than_block_jacobi_to_the_same_residual(dt):
    """On a dense lubricated system the closest pairs' squeeze coupling is what block Jacobi misses: the forest
    reaches the same relative residual in fewer iterations (on this random packing and a random right-hand side
    19 → 15 at 1e-4 and 39 → 31 at 1e-8; on a sheared prepared state with the step's own right-hand side 10–21 → 3:
    docs/performance.md), and both solutions agree to the tolerance."""
    out = {}
    for pc in ("block_jacobi", "forest"):
        st, eng = engine_on(400, 0.56, dt, pc, seed=3)
        res = eng.integrator.resistance
        res.tolerance = 1e-8
        rhs = np.random.default_rng(6).normal(size=(st.n, 6))
        x = np.zeros((st.n, 6))
        it, r = res.solve(rhs, x)
        assert r <= 1e-8
        assert np.linalg.norm(rhs - res.apply(x)) <= 1.01e-8 * np.linalg.norm(rhs)
        out[pc] = it, x
    assert out["forest"][0] <= 0.85 * out["block_jacobi"][0]
    np.testing.assert_allclose(out["forest"][1], out["block_jacobi"][1], rtol=0,
                               atol=1e-6 * np.abs(out["block_jacobi"][1]).max())
