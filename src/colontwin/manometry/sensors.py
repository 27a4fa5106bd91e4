"""The wall's sensors (:class:`colontwin.manometry.sensor_interface.WallSensors`) of both mechanics models: the 3-D
rings (:class:`RingSensors`) and the (r, z) section's points (:class:`AxisymmetricSensors`): deformed inner/outer
radii and the circumferential Cauchy stress at the inner wall, hence Lame's p_i and the rest-zeroed r_profile.

Each sensor k at axial position z_k is a ring of ``n_theta`` material points on the reference inner surface
(r = r_i) and one on the outer surface (r = r_o). From the displacement u the deformed points x = X + u(X) give the
ring-averaged radii about the deformed ring's centroid (invariant to the rigid placement fixed by the point
constraints). The circumferential stress is sigma_c = t . sigma t, t = F N_theta / |F N_theta|, N_theta the reference
circumferential direction (push-forward, so it is tied to the material ring), sampled at the inner ring points from
its DG1 interpolant (the cell's vertex values: the inner-surface value of the innermost cell, not a cell average),
and ring-averaged.

Why the inner surface: Lame's p_i formula is the inverse of sigma_c(r_i) for a thick cylinder, and the paper
evaluates it there ("the intraluminal pressure calculated at r = r_i", where the circumferential fibres lie).
Inserting the wall-averaged stress instead would give p r_i (r_o + r_i)/(r_o^2 + r_i^2), 10 % low for the paper's
tube under pure inflation, because global equilibrium fixes the mean as p r_i / (r_o - r_i) whatever the material.
"""

from __future__ import annotations

import dolfinx_solver  # noqa: F401

import numpy as np
import ufl
from dolfinx import fem

from colontwin.manometry.sensor_interface import WallSensors
from colontwin.sampling import PointSampler, ring_points, sampler_for

#: HRM sensors along the catheter (the paper's 36).
N_SENSORS = 36


def sensor_z(length: float = 50.0, n: int = N_SENSORS) -> np.ndarray:
    """Axial positions (cm) of the n HRM sensors: cell centres z_k = (k - 1/2) L / n, k = 1..n.

    For L = 50 cm and the paper's 36 sensors the spacing is 1.39 cm (clinical catheters: 1-2 cm) and no sensor
    sits on a clamped end."""
    L = float(length)
    if not (np.isfinite(L) and L > 0):
        raise ValueError(f"parameter 'length' must be a positive number of cm, got {length!r}")
    if int(n) != n or n < 1:
        raise ValueError(f"parameter 'n' must be a positive integer, got {n!r}")
    return (np.arange(int(n)) + 0.5) * L / int(n)


def ring_radius(x: np.ndarray) -> np.ndarray:
    """Mean distance (cm) of deformed ring points x (..., n_theta, 3) from the ring's centroid in the x-y plane."""
    c = x[..., :2].mean(axis=-2, keepdims=True)
    return np.hypot(x[..., 0] - c[..., 0], x[..., 1] - c[..., 1]).mean(axis=-1)


def circumferential_stress(F, sigma, mesh):
    """UFL sigma_c = t . sigma t (kPa), t = F N_theta / |F N_theta|, N_theta about the z axis (reference)."""
    X = ufl.SpatialCoordinate(mesh)
    R = ufl.sqrt(X[0] ** 2 + X[1] ** 2)
    N_t = ufl.as_vector([-X[1] / R, X[0] / R, 0.0])
    a = F * N_t
    return ufl.dot(a, sigma * a) / ufl.dot(a, a)


class RingSensors(WallSensors):
    """Rings at axial positions ``z`` (cm) on the reference radii ``r_inner``, ``r_outer`` (cm) of a solver with
    attributes V_u, u, F, sigma, mesh (a :class:`colontwin.mechanics.MechanicsSolver`); the rest state (for
    :meth:`r_profile`) is the solver's state when the rings are built. ``mirror``: the normal of the mirror plane of a
    half-tube mesh (:func:`colontwin.sampling.mirror_normal`): the rings' points on the other side read their mirror
    images (:class:`colontwin.sampling.MirroredSampler`), so the rings are whole."""

    def __init__(self, mechanics, z: np.ndarray, r_inner: float, r_outer: float, n_theta: int = 32,
                 mirror: np.ndarray | None = None):
        if not 0 < r_inner < r_outer:
            raise ValueError(f"need 0 < inner_radius < outer_radius, got {r_inner}, {r_outer}")
        if n_theta < 3:
            raise ValueError("n_theta must be >= 3")
        self.mech = mechanics
        self.z = np.asarray(z, dtype=float)
        self.r_ref = (float(r_inner), float(r_outer))
        self.X_in = ring_points(self.z, r_inner, n_theta)
        self.X_out = ring_points(self.z, r_outer, n_theta)
        self._sample_in = sampler_for(mechanics.V_u, self.X_in, mirror)
        self._sample_out = sampler_for(mechanics.V_u, self.X_out, mirror)
        D1 = fem.functionspace(mechanics.mesh, ("DG", 1))
        self._sig = fem.Function(D1, name="sigma_c")
        self._sig_expr = fem.Expression(circumferential_stress(mechanics.F, mechanics.sigma, mechanics.mesh),
                                        D1.element.interpolation_points)
        self._sample_sig = sampler_for(D1, self.X_in, mirror)
        self._zero()

    def radii(self) -> tuple[np.ndarray, np.ndarray]:
        """(r_inner, r_outer) (cm), deformed, ring-averaged, each (len(z),)."""
        u = self.mech.u
        return ring_radius(self.X_in + self._sample_in(u)), ring_radius(self.X_out + self._sample_out(u))

    def sigma_c_samples(self) -> np.ndarray:
        """The circumferential Cauchy stress at each inner ring point ``X_in`` (kPa), (len(z), n_theta)."""
        self._sig.interpolate(self._sig_expr)
        return self._sample_sig(self._sig)

    def sigma_c(self) -> np.ndarray:
        """Ring-averaged circumferential Cauchy stress at the inner wall (kPa), (len(z),)."""
        return self.sigma_c_samples().mean(axis=-1)


class AxisymmetricSensors(WallSensors):
    """HRM outputs of a :class:`colontwin.mechanics.axisymmetric.AxisymmetricSolver` at axial positions ``z`` (cm):
    the material points (r_inner, z) and (r_outer, z) of the reference section (default radii: the solver's). Same
    definitions as the 3-D rings (:class:`RingSensors`): deformed radii R + u_r, and sigma_c = sigma_theta-theta (the
    circumferential direction is e_theta exactly) sampled at the inner wall from its DG1 interpolant (at a cell
    boundary: the mean of the two sides). The rest state (for :meth:`r_profile`) is the solver's state when built."""

    def __init__(self, mechanics, z: np.ndarray, r_inner: float | None = None, r_outer: float | None = None):
        self.mech = mechanics
        self.z = np.atleast_1d(np.asarray(z, dtype=float))
        ri = mechanics.r_inner if r_inner is None else float(r_inner)
        ro = mechanics.r_outer if r_outer is None else float(r_outer)
        self.r_ref = (ri, ro)
        pts = lambda r: np.stack([np.full_like(self.z, r), self.z, np.zeros_like(self.z)], axis=-1)  # noqa: E731
        self._in, self._out = PointSampler(mechanics.V_u, pts(ri)), PointSampler(mechanics.V_u, pts(ro))
        D1 = fem.functionspace(mechanics.mesh, ("DG", 1))
        self._sig = fem.Function(D1, name="sigma_c")
        self._sig_expr = fem.Expression(mechanics.sigma[1, 1], D1.element.interpolation_points)
        # sigma_c is discontinuous across cells: at a sensor on a cell boundary (a vertex of the inner edge) the
        # mean of the two one-sided values z -+ delta, elsewhere the value of the containing cell
        delta = 1e-9 * max(mechanics.length, 1.0)
        side = lambda dz: np.stack([np.full_like(self.z, ri), np.clip(self.z + dz, 0.0, mechanics.length),  # noqa: E731
                                    np.zeros_like(self.z)], axis=-1)
        self._sample_sig = [PointSampler(D1, side(-delta)), PointSampler(D1, side(delta))]
        self._zero()

    def radii(self) -> tuple[np.ndarray, np.ndarray]:
        """(r_inner, r_outer) (cm), deformed, each (len(z),)."""
        u = self.mech.u
        return self.r_ref[0] + self._in(u)[:, 0], self.r_ref[1] + self._out(u)[:, 0]

    def sigma_c(self) -> np.ndarray:
        """Circumferential Cauchy stress at the inner wall (kPa), (len(z),)."""
        self._sig.interpolate(self._sig_expr)
        return 0.5 * (self._sample_sig[0](self._sig) + self._sample_sig[1](self._sig))
