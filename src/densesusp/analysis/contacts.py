"""Contact network: clusters, the largest cluster, and percolation across periodic and Lees–Edwards images.

Particles in contact (frictional contacts from the trajectory, or pairs closer than ``contact_distance``) are
the edges of a graph; clusters are its connected components (scipy.sparse.csgraph). With sizes (a frame with
``radii``) ``contact_distance`` is in units of each pair's contact distance: i and j touch when
r_ij < contact_distance (a_i + a_j), which is r < contact_distance for spheres of d = 1.

Percolation. Each edge (i, j) carries the lattice image ``k_ij = (k_x, k_y, k_z)`` (integers) that takes j's
stored position to the image nearest i: ``r_j + k_x a1 + k_y a2 + k_z a3 − r_i`` is the minimum-image
separation, with the Lees–Edwards lattice ``a1 = (Lx, 0, 0)``, ``a2 = (0, Ly, 0)``, ``a3 = (shift, 0, Lz)``
(the image across the z face is shifted by γ Lz). A breadth-first spanning tree assigns each particle an image
``u_i`` (u_j = u_i + k_ij along tree edges); every other edge closes a cycle whose net winding is
``w = u_i + k_ij − u_j``. A cluster percolates iff some cycle has w ≠ 0: it is connected to its own periodic
image, i.e. it spans the box. ``directions`` report the nonzero components of w in the lattice basis (a chain
through the sheared z face winds in a3: k_z ≠ 0), ``dimension`` the rank of the winding vectors (1: a chain or
sheet spanning one way, 3: a network spanning all ways). A cluster that only touches its images without
closing on itself does not percolate.
"""

from __future__ import annotations

import numba
import numpy as np
from scipy.sparse import coo_matrix
from scipy.sparse.csgraph import connected_components

from ..errors import InputError
from .base import Compute, Result, as_frame, computed, neighbor_bonds
from .neighbors import sphere_pairs


def image_offsets(frame, pairs: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Minimum-image separations d_ij and the integer lattice images k_ij of edges (i, j)."""
    box = frame.box
    raw = frame.positions[pairs[:, 1]] - frame.positions[pairs[:, 0]]
    dmin = box.minimum_image(raw.copy())
    delta = dmin - raw
    kz = np.round(delta[:, 2] / box.lz)
    ky = np.round(delta[:, 1] / box.ly)
    kx = np.round((delta[:, 0] - kz * box.shift) / box.lx)
    return dmin, np.stack([kx, ky, kz], axis=1).astype(np.int64)


@numba.njit(cache=True)
def _bfs_windings(n, indptr, nbr, koff):
    """BFS over a CSR graph with edge images; returns labels, images u, and (cluster, w) of nonzero windings."""
    label = -np.ones(n, dtype=np.int64)
    u = np.zeros((n, 3), dtype=np.int64)
    queue = np.empty(n, dtype=np.int64)
    wind_c = np.empty(len(nbr), dtype=np.int64)
    wind_w = np.empty((len(nbr), 3), dtype=np.int64)
    nw = 0
    nlab = 0
    for root in range(n):
        if label[root] >= 0:
            continue
        label[root] = nlab
        head = 0
        tail = 0
        queue[tail] = root
        tail += 1
        while head < tail:
            i = queue[head]
            head += 1
            for p in range(indptr[i], indptr[i + 1]):
                j = nbr[p]
                if label[j] < 0:
                    label[j] = nlab
                    for a in range(3):
                        u[j, a] = u[i, a] + koff[p, a]
                    queue[tail] = j
                    tail += 1
                else:
                    w0 = u[i, 0] + koff[p, 0] - u[j, 0]
                    w1 = u[i, 1] + koff[p, 1] - u[j, 1]
                    w2 = u[i, 2] + koff[p, 2] - u[j, 2]
                    if w0 != 0 or w1 != 0 or w2 != 0:
                        wind_c[nw] = nlab
                        wind_w[nw, 0] = w0
                        wind_w[nw, 1] = w1
                        wind_w[nw, 2] = w2
                        nw += 1
        nlab += 1
    return label, u, wind_c[:nw], wind_w[:nw]


def periodic_clusters(frame, pairs: np.ndarray):
    """Connected components of the graph with edges ``pairs`` (M, 2) under the frame's periodic and Lees–Edwards
    images: (label per particle, image u per particle, cluster of each nonzero winding, the winding vectors)."""
    n = frame.n
    pairs = np.asarray(pairs, dtype=np.int64).reshape(-1, 2)
    k = image_offsets(frame, pairs)[1] if len(pairs) else np.zeros((0, 3), dtype=np.int64)
    # directed edges both ways, in CSR order
    src = np.concatenate([pairs[:, 0], pairs[:, 1]])
    dst = np.concatenate([pairs[:, 1], pairs[:, 0]])
    kk = np.concatenate([k, -k])
    order = np.argsort(src, kind="stable")
    src, dst, kk = src[order], dst[order], kk[order]
    indptr = np.zeros(n + 1, dtype=np.int64)
    np.cumsum(np.bincount(src, minlength=n), out=indptr[1:])
    label, u, wc, ww = _bfs_windings(n, indptr, dst.astype(np.int64), np.ascontiguousarray(kk))
    # the BFS partition must be scipy's
    g = coo_matrix((np.ones(len(pairs)), (pairs[:, 0], pairs[:, 1])), shape=(n, n))
    ncomp, _ = connected_components(g, directed=False)
    assert ncomp == (label.max() + 1 if n else 0)
    return label, u, wc, ww


def winding_directions(n_clusters: int, wind_cluster: np.ndarray, windings: np.ndarray) -> np.ndarray:
    """(n_clusters, 3) bool: the cluster has a cycle winding along a1 (x), a2 (y), a3 (z)."""
    dirs = np.zeros((n_clusters, 3), dtype=bool)
    if len(wind_cluster):
        np.logical_or.at(dirs, wind_cluster, windings != 0)
    return dirs


class ContactNetwork(Compute):
    """Clusters of the contact graph and their percolation (see module docstring).

    Parameters
    ----------
    contact_distance: when the frame carries no contacts, pairs with r < contact_distance are in contact
        (default 1.0 = d, touching or overlapping spheres; with sizes r < contact_distance (a_i + a_j)); None
        requires contacts in the frame.
    """

    pairs = Result("Contact pairs (Nb, 2).")
    labels = Result("Cluster id per particle (isolated particles are clusters of size 1).")
    images = Result("Lattice image of each particle along the spanning tree.")
    cluster_sizes = Result("Particles per cluster.")
    coordination = Result("Contacts per particle.")
    cluster_directions = Result("Per cluster, (n_clusters, 3) bool: winds along a1 (x), a2 (y), a3 (z, sheared face).")
    largest_cluster = Result("Id of the largest cluster.")
    windings = Result("(cluster, winding vector) of every cycle with nonzero winding.")

    def __init__(self, contact_distance: float | None = 1.0):
        self.contact_distance = contact_distance

    def compute(self, system, contacts=None, neighbors=None) -> "ContactNetwork":
        """Clusters of ``contacts`` (default: the frame's, else pairs closer than contact_distance); ``neighbors``
        (as freud's Cluster takes them: a NeighborList, query arguments or (Nb, 2) pairs) are the contacts instead."""
        frame = as_frame(system)
        if neighbors is not None:
            if contacts is not None:
                raise InputError("ContactNetwork.compute: give contacts= or neighbors=, not both")
            i, j = neighbor_bonds(frame, neighbors, "ContactNetwork")
            pairs = np.unique(np.sort(np.stack([i, j], axis=1), axis=1), axis=0) if len(i) else np.zeros((0, 2), int)
            contacts = pairs[pairs[:, 0] != pairs[:, 1]]
        return self._guarded(self._compute, frame, contacts)

    def _compute(self, frame, contacts=None) -> None:
        n = frame.n
        if contacts is None:
            contacts = frame.contacts
        if contacts is None:
            if self.contact_distance is None:
                raise InputError("ContactNetwork: the frame has no contacts and contact_distance is None: give "
                                 "contact_distance (pairs closer than it touch) or a frame written with contacts")
            c = float(self.contact_distance)
            if frame.radii is None:
                pl = sphere_pairs(frame, c)
                keep = pl.i < pl.j
            else:  # size-aware: within c (a_i + a_j), searched out to the largest pair's
                pl = sphere_pairs(frame, c * 2.0 * float(frame.radii.max()))
                keep = (pl.i < pl.j) & (pl.r < c * (frame.radii[pl.i] + frame.radii[pl.j]))
            contacts = np.stack([pl.i[keep], pl.j[keep]], axis=1)
        contacts = np.asarray(contacts, dtype=np.int64).reshape(-1, 2)
        contacts = contacts[contacts[:, 0] != contacts[:, 1]]
        self.pairs = contacts
        label, u, wc, ww = periodic_clusters(frame, contacts)
        ncomp = int(label.max()) + 1 if n else 0
        self.labels = label
        self.images = u
        sizes = np.bincount(label, minlength=ncomp)
        self.cluster_sizes = sizes
        self.coordination = np.bincount(contacts.ravel(), minlength=n)
        self.cluster_directions = winding_directions(ncomp, wc, ww)
        self.windings = (wc, ww)
        self.largest_cluster = int(np.argmax(sizes)) if n else -1

    # ------------------------------------------------------------------ results
    @computed
    def n_contacts(self) -> int:
        return len(self.pairs)

    @computed
    def mean_coordination(self) -> float:
        return float(self.coordination.mean()) if len(self.coordination) else 0.0

    @computed
    def n_clusters(self) -> int:
        """Clusters of at least two particles."""
        return int(np.sum(self.cluster_sizes >= 2))

    @computed
    def largest_cluster_size(self) -> int:
        return int(self.cluster_sizes[self.largest_cluster]) if self.largest_cluster >= 0 else 0

    @computed
    def largest_cluster_fraction(self) -> float:
        return self.largest_cluster_size / max(1, len(self.labels))

    @computed
    def cluster_percolates(self) -> np.ndarray:
        """Per cluster: spans the box (a cycle with nonzero winding)."""
        return self.cluster_directions.any(axis=1)

    @computed
    def percolating(self) -> bool:
        """Does any cluster percolate?"""
        return bool(self.cluster_directions.any())

    @computed
    def largest_percolates(self) -> bool:
        c = self.largest_cluster
        return bool(self.cluster_directions[c].any()) if c >= 0 else False

    @computed
    def percolation_directions(self) -> np.ndarray:
        """Lattice directions (a1, a2, a3) along which any cluster winds."""
        return self.cluster_directions.any(axis=0)

    def dimension(self, cluster: int | None = None) -> int:
        """Rank of the winding vectors of a cluster (default: the largest)."""
        c = self.largest_cluster if cluster is None else cluster
        wc, ww = self.windings
        w = ww[wc == c]
        if len(w) == 0:
            return 0
        return int(np.linalg.matrix_rank(np.unique(w, axis=0).astype(float)))
