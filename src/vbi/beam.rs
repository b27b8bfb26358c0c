//! Euler–Bernoulli finite-element beam (thesis Section 3.2, Eq. 3.1–3.4).
//!
//! Two-node Hermitian elements with a vertical translation `w` (up positive) and a rotation
//! `θ = dw/dx` per node; consistent mass; Rayleigh damping `C = αM + βK` with
//! `α = 2ζω₁ω₂/(ω₁+ω₂)`, `β = 2ζ/(ω₁+ω₂)` from the model's first two frequencies
//! (Eq. 3.2–3.4). Supports are pinned, fixed, or vertical / rotational springs at nodes, so
//! continuous spans are beams with intermediate supports; a damaged zone scales the EI of the
//! elements whose centres lie inside it (as in VBI-2D).
//!
//! Bending moment is sagging-positive, `M = EI·w''`. The midspan moment is recovered from the
//! equilibrium of the two elements that meet at the midspan node,
//! `M = [kₑuₑ + mₑüₑ + α·mₑu̇ₑ − fₑ]` at the node (right end of the left element, left end of
//! the right element, averaged), which is exact for static loads anywhere on the elements and
//! includes the local effect of a wheel on those elements. The stiffness-proportional damping
//! force `β·kₑu̇ₑ` is left out on purpose: it is a viscous stress, and a strain gauge sees the
//! elastic moment `EI·κ` only.

use super::VbiError;
use crate::check::{Checker, ConfigError};
use nalgebra::{DMatrix, DVector, SymmetricEigen};
use serde::{Deserialize, Serialize};

/// Gravitational acceleration used throughout, m/s².
pub const G_MPS2: f64 = 9.81;

/// What a support restrains.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(tag = "kind", rename_all = "snake_case")]
pub enum SupportKind {
    /// Vertical translation fixed, rotation free.
    Pinned,
    /// Vertical translation and rotation fixed.
    Fixed,
    /// Elastic vertical support, N/m.
    VerticalSpring { k_n_per_m: f64 },
    /// Elastic rotational restraint, N·m/rad.
    RotationalSpring { k_nm_per_rad: f64 },
}

/// A support at a node of the mesh.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct Support {
    /// Position along the beam from the entry end, m (must fall on a node).
    pub x_m: f64,
    /// What it restrains.
    #[serde(flatten)]
    pub kind: SupportKind,
}

/// A zone of reduced stiffness (damage): EI × (1 − `reduction`) for elements whose centre
/// lies in `[x_start_m, x_end_m]`.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct Damage {
    /// Start of the zone, m.
    pub x_start_m: f64,
    /// End of the zone, m.
    pub x_end_m: f64,
    /// Fractional stiffness loss, 0 ≤ r < 1.
    pub reduction: f64,
}

/// Everything that defines a beam model.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct BeamSpec {
    /// Total length, m.
    pub length_m: f64,
    /// Flexural rigidity, N·m².
    pub ei_nm2: f64,
    /// Mass per metre, kg/m.
    pub mass_per_m_kg: f64,
    /// Damping ratio of modes 1 and 2 (0.03 for 3 %).
    pub damping_ratio: f64,
    /// Number of elements (even, so a node sits at midspan).
    pub n_elements: usize,
    /// Supports; empty means simply supported (pinned at both ends).
    #[serde(default)]
    pub supports: Vec<Support>,
    /// Zones of stiffness loss.
    #[serde(default)]
    pub damage: Vec<Damage>,
}

impl BeamSpec {
    /// Simply supported beam with the default mesh of 20 elements.
    pub fn simply_supported(length_m: f64, ei_nm2: f64, mass_per_m_kg: f64, zeta: f64) -> Self {
        BeamSpec {
            length_m,
            ei_nm2,
            mass_per_m_kg,
            damping_ratio: zeta,
            n_elements: 20,
            supports: Vec::new(),
            damage: Vec::new(),
        }
    }

    /// Simply supported beam defined by span, mass and first frequency: EI from Eq. 8.5,
    /// `EI = μ·(2·L²·fn/π)²`.
    pub fn from_frequency(length_m: f64, mass_per_m_kg: f64, fn_hz: f64, zeta: f64) -> Self {
        let ei = ei_from_frequency(length_m, mass_per_m_kg, fn_hz);
        Self::simply_supported(length_m, ei, mass_per_m_kg, zeta)
    }

    /// Same beam with another mesh.
    pub fn with_elements(mut self, n: usize) -> Self {
        self.n_elements = n;
        self
    }

    /// Check every parameter; every error names its key.
    pub fn validate(&self) -> Result<(), Vec<ConfigError>> {
        let mut c = Checker::section("bridge");
        c.positive("length_m", self.length_m);
        c.positive("ei_nm2", self.ei_nm2);
        c.positive("mass_per_m_kg", self.mass_per_m_kg);
        let z = self.damping_ratio;
        c.check("damping_ratio", z, (0.0..1.0).contains(&z), "in [0, 1)");
        if self.n_elements < 2 || self.n_elements % 2 != 0 || self.n_elements > 2000 {
            c.fail("n_elements", "even and in 2..=2000", self.n_elements);
        }
        for (i, d) in self.damage.iter().enumerate() {
            if !(0.0..1.0).contains(&d.reduction) || d.x_end_m < d.x_start_m {
                c.invalid(
                    &format!("damage[{i}]"),
                    format!("needs 0 <= reduction < 1 and x_end_m >= x_start_m, got {d:?}"),
                );
            }
        }
        c.finish()
    }
}

/// EI from span, mass per metre and first frequency of a simply supported beam (Eq. 8.5).
pub fn ei_from_frequency(length_m: f64, mass_per_m_kg: f64, fn_hz: f64) -> f64 {
    let s = 2.0 * length_m * length_m * fn_hz / std::f64::consts::PI;
    mass_per_m_kg * s * s
}

/// First natural frequency of a simply supported Euler–Bernoulli beam, Hz (Eq. 8.5).
pub fn fn_simply_supported(length_m: f64, ei_nm2: f64, mass_per_m_kg: f64) -> f64 {
    std::f64::consts::PI / (2.0 * length_m * length_m) * (ei_nm2 / mass_per_m_kg).sqrt()
}

/// Hermite cubic shape functions of an element of length `l` at local `ξ ∈ [0, 1]`:
/// values `N` and slopes `dN/dx`, in the order (w₁, θ₁, w₂, θ₂).
pub fn hermite(l: f64, xi: f64) -> ([f64; 4], [f64; 4]) {
    let (x2, x3) = (xi * xi, xi * xi * xi);
    let n = [
        1.0 - 3.0 * x2 + 2.0 * x3,
        l * (xi - 2.0 * x2 + x3),
        3.0 * x2 - 2.0 * x3,
        l * (x3 - x2),
    ];
    let d = [
        (-6.0 * xi + 6.0 * x2) / l,
        1.0 - 4.0 * xi + 3.0 * x2,
        (6.0 * xi - 6.0 * x2) / l,
        3.0 * x2 - 2.0 * xi,
    ];
    (n, d)
}

/// Element stiffness matrix `EI/l³·[...]` (row-major 4×4).
pub fn element_stiffness(ei: f64, l: f64) -> [[f64; 4]; 4] {
    let c = ei / (l * l * l);
    let l2 = l * l;
    [
        [12.0 * c, 6.0 * l * c, -12.0 * c, 6.0 * l * c],
        [6.0 * l * c, 4.0 * l2 * c, -6.0 * l * c, 2.0 * l2 * c],
        [-12.0 * c, -6.0 * l * c, 12.0 * c, -6.0 * l * c],
        [6.0 * l * c, 2.0 * l2 * c, -6.0 * l * c, 4.0 * l2 * c],
    ]
}

/// Consistent element mass matrix `μl/420·[...]`.
pub fn element_mass(mu: f64, l: f64) -> [[f64; 4]; 4] {
    let c = mu * l / 420.0;
    let l2 = l * l;
    [
        [156.0 * c, 22.0 * l * c, 54.0 * c, -13.0 * l * c],
        [22.0 * l * c, 4.0 * l2 * c, 13.0 * l * c, -3.0 * l2 * c],
        [54.0 * c, 13.0 * l * c, 156.0 * c, -22.0 * l * c],
        [-13.0 * l * c, -3.0 * l2 * c, -22.0 * l * c, 4.0 * l2 * c],
    ]
}

/// Where a point of the beam lies: element, local coordinate, the element's free-DOF indices
/// (`None` for a restrained DOF) and its shape functions there.
#[derive(Debug, Clone, Copy)]
pub struct PointOnBeam {
    /// Element index.
    pub element: usize,
    /// Free-DOF index of each element DOF.
    pub dofs: [Option<usize>; 4],
    /// Shape function values.
    pub n: [f64; 4],
    /// Shape function slopes, 1/m.
    pub dn: [f64; 4],
}

/// An assembled beam: matrices over the free DOFs and what is needed to recover results.
#[derive(Debug, Clone)]
pub struct Beam {
    /// The specification it was built from.
    pub spec: BeamSpec,
    /// Element length, m.
    pub le_m: f64,
    /// EI of each element, N·m².
    pub ei_el: Vec<f64>,
    /// Free-DOF index of every global DOF (2 per node).
    pub free_index: Vec<Option<usize>>,
    /// Number of free DOFs.
    pub n_free: usize,
    /// Stiffness over free DOFs (supports' springs included).
    pub k: DMatrix<f64>,
    /// Consistent mass over free DOFs.
    pub m: DMatrix<f64>,
    /// Rayleigh damping over free DOFs.
    pub c: DMatrix<f64>,
    /// Rayleigh constants (α, β).
    pub rayleigh: (f64, f64),
    /// Natural circular frequencies, rad/s, ascending.
    pub omegas: Vec<f64>,
    /// Mass-normalised mode shapes over free DOFs, one column per frequency of `omegas`.
    pub modes: DMatrix<f64>,
    /// Midspan node index.
    pub mid_node: usize,
    /// Static midspan moment per unit nodal force: `M = ζ·F − local(F)`.
    zeta_static: DVector<f64>,
}

impl Beam {
    /// Assemble the model; fails on an invalid specification or a support off the mesh.
    pub fn new(spec: &BeamSpec) -> Result<Beam, VbiError> {
        spec.validate().map_err(VbiError::Invalid)?;
        let ne = spec.n_elements;
        let le = spec.length_m / ne as f64;
        let n_nodes = ne + 1;
        let ndof = 2 * n_nodes;
        let ei_el: Vec<f64> = (0..ne)
            .map(|e| {
                let xc = (e as f64 + 0.5) * le;
                let mut ei = spec.ei_nm2;
                for d in &spec.damage {
                    if xc >= d.x_start_m && xc <= d.x_end_m {
                        ei *= 1.0 - d.reduction;
                    }
                }
                ei
            })
            .collect();
        // Global matrices.
        let mut kg = DMatrix::<f64>::zeros(ndof, ndof);
        let mut mg = DMatrix::<f64>::zeros(ndof, ndof);
        for e in 0..ne {
            let ke = element_stiffness(ei_el[e], le);
            let me = element_mass(spec.mass_per_m_kg, le);
            for a in 0..4 {
                for b in 0..4 {
                    kg[(2 * e + a, 2 * e + b)] += ke[a][b];
                    mg[(2 * e + a, 2 * e + b)] += me[a][b];
                }
            }
        }
        // Supports.
        let default_supports = [
            Support {
                x_m: 0.0,
                kind: SupportKind::Pinned,
            },
            Support {
                x_m: spec.length_m,
                kind: SupportKind::Pinned,
            },
        ];
        let supports: &[Support] = if spec.supports.is_empty() {
            &default_supports
        } else {
            &spec.supports
        };
        let mut restrained = vec![false; ndof];
        for (i, s) in supports.iter().enumerate() {
            let pos = s.x_m / le;
            let node = pos.round();
            if !(s.x_m.is_finite()) || (pos - node).abs() > 1e-6 || node < 0.0 || node > ne as f64 {
                return Err(VbiError::Parameter {
                    key: format!("bridge.supports[{i}].x_m"),
                    why: format!(
                        "{} m is not on a node of the mesh (element length {le} m)",
                        s.x_m
                    ),
                });
            }
            let node = node as usize;
            match s.kind {
                SupportKind::Pinned => restrained[2 * node] = true,
                SupportKind::Fixed => {
                    restrained[2 * node] = true;
                    restrained[2 * node + 1] = true;
                }
                SupportKind::VerticalSpring { k_n_per_m } => kg[(2 * node, 2 * node)] += k_n_per_m,
                SupportKind::RotationalSpring { k_nm_per_rad } => {
                    kg[(2 * node + 1, 2 * node + 1)] += k_nm_per_rad
                }
            }
        }
        let mut free_index = vec![None; ndof];
        let mut n_free = 0;
        for (g, r) in restrained.iter().enumerate() {
            if !r {
                free_index[g] = Some(n_free);
                n_free += 1;
            }
        }
        let reduce = |a: &DMatrix<f64>| {
            let mut out = DMatrix::<f64>::zeros(n_free, n_free);
            for i in 0..ndof {
                let Some(fi) = free_index[i] else { continue };
                for j in 0..ndof {
                    if let Some(fj) = free_index[j] {
                        out[(fi, fj)] = a[(i, j)];
                    }
                }
            }
            out
        };
        let k = reduce(&kg);
        let m = reduce(&mg);
        let (omegas, modes) = generalized_modes(&k, &m).ok_or(VbiError::Singular {
            what: "bridge stiffness/mass (is the beam a mechanism? check supports)".into(),
        })?;
        if omegas.len() < 2 || omegas[0] <= 0.0 {
            return Err(VbiError::Singular {
                what: "bridge: first natural frequency is not positive (check supports)".into(),
            });
        }
        let (w1, w2) = (omegas[0], omegas[1]);
        let zeta = spec.damping_ratio;
        let alpha = 2.0 * zeta * w1 * w2 / (w1 + w2);
        let beta = 2.0 * zeta / (w1 + w2);
        let c = &m * alpha + &k * beta;
        let mut beam = Beam {
            spec: spec.clone(),
            le_m: le,
            ei_el,
            free_index,
            n_free,
            k,
            m,
            c,
            rayleigh: (alpha, beta),
            omegas,
            modes,
            mid_node: ne / 2,
            zeta_static: DVector::zeros(0),
        };
        // ζ = K⁻¹ r with r the midspan recovery row for the stiffness part.
        let r = beam.recovery_row_stiffness();
        let chol = beam.k.clone().cholesky().ok_or(VbiError::Singular {
            what: "bridge stiffness is not positive definite".into(),
        })?;
        beam.zeta_static = chol.solve(&r);
        Ok(beam)
    }

    /// Natural frequencies, Hz.
    pub fn frequencies_hz(&self) -> Vec<f64> {
        self.omegas
            .iter()
            .map(|w| w / (2.0 * std::f64::consts::PI))
            .collect()
    }

    /// Free-DOF index of the midspan vertical translation (None if restrained there).
    pub fn mid_w_dof(&self) -> Option<usize> {
        self.free_index[2 * self.mid_node]
    }

    /// Free-DOF index of global DOF `g`.
    pub fn free(&self, g: usize) -> Option<usize> {
        self.free_index[g]
    }

    /// Locate `x_m` on the beam; `None` when off the beam.
    pub fn locate(&self, x_m: f64) -> Option<PointOnBeam> {
        let len = self.spec.length_m;
        if !(0.0..=len).contains(&x_m) {
            return None;
        }
        let ne = self.spec.n_elements;
        let e = ((x_m / self.le_m) as usize).min(ne - 1);
        let xi = (x_m - e as f64 * self.le_m) / self.le_m;
        let (n, dn) = hermite(self.le_m, xi);
        let dofs = [
            self.free_index[2 * e],
            self.free_index[2 * e + 1],
            self.free_index[2 * e + 2],
            self.free_index[2 * e + 3],
        ];
        Some(PointOnBeam {
            element: e,
            dofs,
            n,
            dn,
        })
    }

    /// Deflection at `x_m` from free-DOF displacements `u` (0 off the beam).
    pub fn deflection_at(&self, u: &[f64], x_m: f64) -> f64 {
        match self.locate(x_m) {
            Some(p) => p
                .dofs
                .iter()
                .zip(p.n)
                .filter_map(|(d, n)| d.map(|d| u[d] * n))
                .sum(),
            None => 0.0,
        }
    }

    /// Element DOF values of element `e` from free-DOF vector `u`.
    pub fn element_values(&self, u: &[f64], e: usize) -> [f64; 4] {
        let mut out = [0.0; 4];
        for (a, o) in out.iter_mut().enumerate() {
            if let Some(f) = self.free_index[2 * e + a] {
                *o = u[f];
            }
        }
        out
    }

    /// Stiffness part of the midspan recovery as a row over free DOFs.
    fn recovery_row_stiffness(&self) -> DVector<f64> {
        let mut r = DVector::zeros(self.n_free);
        let (el, er) = (self.mid_node - 1, self.mid_node);
        let kl = element_stiffness(self.ei_el[el], self.le_m);
        let kr = element_stiffness(self.ei_el[er], self.le_m);
        for b in 0..4 {
            if let Some(f) = self.free_index[2 * el + b] {
                r[f] += 0.5 * kl[3][b];
            }
            if let Some(f) = self.free_index[2 * er + b] {
                r[f] -= 0.5 * kr[1][b];
            }
        }
        r
    }

    /// Sagging midspan moment, N·m, from the state (u, u̇, ü over free DOFs) and the point
    /// forces acting on the beam (`(x_m, force_n)`, up positive), by element equilibrium.
    pub fn midspan_moment(&self, u: &[f64], v: &[f64], a: &[f64], forces: &[(f64, f64)]) -> f64 {
        let (el, er) = (self.mid_node - 1, self.mid_node);
        let alpha = self.rayleigh.0;
        let me = element_mass(self.spec.mass_per_m_kg, self.le_m);
        let end_force = |e: usize, row: usize| -> f64 {
            let ke = element_stiffness(self.ei_el[e], self.le_m);
            let ue = self.element_values(u, e);
            let ve = self.element_values(v, e);
            let ae = self.element_values(a, e);
            let mut s = 0.0;
            for b in 0..4 {
                s += ke[row][b] * ue[b] + me[row][b] * (ae[b] + alpha * ve[b]);
            }
            // Equivalent nodal load of the point forces on this element.
            for &(x, f) in forces {
                if let Some(p) = self.locate_in_element(x, e) {
                    s -= f * p[row];
                }
            }
            s
        };
        0.5 * (end_force(el, 3) - end_force(er, 1))
    }

    /// Shape function values of element `e` at `x`, when `x` lies on that element.
    fn locate_in_element(&self, x: f64, e: usize) -> Option<[f64; 4]> {
        let x0 = e as f64 * self.le_m;
        if x < x0 || x > x0 + self.le_m {
            return None;
        }
        // A force exactly on the shared node belongs to one element only.
        let p = self.locate(x)?;
        if p.element != e {
            return None;
        }
        Some(p.n)
    }

    /// Static sagging midspan moment, N·m, under point forces `(x_m, force_n)` (up positive):
    /// the FE static solution's moment, by the same recovery as [`Beam::midspan_moment`].
    pub fn static_midspan_moment(&self, forces: &[(f64, f64)]) -> f64 {
        let mut m = 0.0;
        let (el, er) = (self.mid_node - 1, self.mid_node);
        for &(x, f) in forces {
            let Some(p) = self.locate(x) else { continue };
            for (d, n) in p.dofs.iter().zip(p.n) {
                if let Some(d) = d {
                    m += self.zeta_static[*d] * f * n;
                }
            }
            if p.element == el {
                m -= 0.5 * f * p.n[3];
            }
            if p.element == er {
                m += 0.5 * f * p.n[1];
            }
        }
        m
    }

    /// Static midspan moment per unit downward force at `x_m` (influence line), N·m/N.
    pub fn influence_moment(&self, x_m: f64) -> f64 {
        self.static_midspan_moment(&[(x_m, -1.0)])
    }

    /// Equivalent nodal force vector (free DOFs) of point forces `(x_m, force_n)`.
    pub fn nodal_forces(&self, forces: &[(f64, f64)]) -> DVector<f64> {
        let mut f = DVector::zeros(self.n_free);
        for &(x, fx) in forces {
            if let Some(p) = self.locate(x) {
                for (d, n) in p.dofs.iter().zip(p.n) {
                    if let Some(d) = d {
                        f[*d] += fx * n;
                    }
                }
            }
        }
        f
    }

    /// Static displacements (free DOFs) under point forces.
    pub fn static_displacements(&self, forces: &[(f64, f64)]) -> Result<DVector<f64>, VbiError> {
        let chol = self.k.clone().cholesky().ok_or(VbiError::Singular {
            what: "bridge stiffness".into(),
        })?;
        Ok(chol.solve(&self.nodal_forces(forces)))
    }

    /// Reaction force at a restrained vertical DOF of node `node`, N (up positive), for
    /// static point forces.
    pub fn static_reaction(&self, forces: &[(f64, f64)], node: usize) -> Result<f64, VbiError> {
        let u = self.static_displacements(forces)?;
        // Reaction = Σ_elements (k_e u_e − f_e) at that DOF, from the full element matrices.
        let ne = self.spec.n_elements;
        let mut r = 0.0;
        // The element to the left of the node sees it as its second node (row 2), the one
        // to the right as its first (row 0).
        let adjacent = [
            (node.checked_sub(1), 2),
            (Some(node).filter(|&e| e < ne), 0),
        ];
        for (e, row) in adjacent {
            let Some(e) = e else { continue };
            let ke = element_stiffness(self.ei_el[e], self.le_m);
            let ue = self.element_values(u.as_slice(), e);
            for b in 0..4 {
                r += ke[row][b] * ue[b];
            }
            for &(x, f) in forces {
                if let Some(n) = self.locate_in_element(x, e) {
                    r -= f * n[row];
                }
            }
        }
        Ok(r)
    }
}

/// Modes of `K φ = ω² M φ`: the circular frequencies ascending (a negative eigenvalue gives
/// a negative ω, so a mechanism shows) and Φ, mass-normalised (`φᵀMφ = 1`), one column
/// per frequency.
pub fn generalized_modes(k: &DMatrix<f64>, m: &DMatrix<f64>) -> Option<(Vec<f64>, DMatrix<f64>)> {
    let l = m.clone().cholesky()?.l();
    let linv = l.clone().try_inverse()?;
    let a = &linv * k * linv.transpose();
    let a = (&a + a.transpose()) * 0.5;
    let eig = SymmetricEigen::new(a);
    let mut order: Vec<usize> = (0..eig.eigenvalues.len()).collect();
    order.sort_by(|&i, &j| eig.eigenvalues[i].total_cmp(&eig.eigenvalues[j]));
    let lt_inv = linv.transpose();
    let mut phi = DMatrix::<f64>::zeros(k.nrows(), order.len());
    let mut omegas = Vec::with_capacity(order.len());
    for (c, &i) in order.iter().enumerate() {
        phi.set_column(c, &(&lt_inv * eig.eigenvectors.column(i)));
        let l = eig.eigenvalues[i];
        omegas.push(if l > 0.0 { l.sqrt() } else { -(-l).sqrt() });
    }
    Some((omegas, phi))
}

#[cfg(test)]
mod tests {
    use super::*;

    fn ss(l: f64) -> Beam {
        Beam::new(&BeamSpec::simply_supported(l, 4.9e10, 18358.0, 0.03)).unwrap()
    }

    #[test]
    fn static_point_load_matches_influence_line_anywhere() {
        let b = ss(25.0);
        for i in 0..=97 {
            let x = 25.0 * i as f64 / 97.0;
            let exact = if x <= 12.5 { x / 2.0 } else { (25.0 - x) / 2.0 };
            let fe = b.influence_moment(x);
            assert!(
                (fe - exact).abs() <= 1e-9 * 6.25,
                "x = {x}: FE {fe} vs influence line {exact}"
            );
        }
    }

    #[test]
    fn simply_supported_modes_match_closed_form() {
        let b = ss(25.0);
        let f = b.frequencies_hz();
        for n in 1..=4 {
            let exact = (n as f64 * std::f64::consts::PI / 25.0).powi(2)
                * (4.9e10f64 / 18358.0).sqrt()
                / (2.0 * std::f64::consts::PI);
            let rel = (f[n - 1] - exact).abs() / exact;
            assert!(rel < 0.01, "mode {n}: {} vs {exact}", f[n - 1]);
        }
    }

    #[test]
    fn two_span_continuous_beam_reactions_closed_form() {
        // Two equal spans l, point load P at the middle of span 1:
        // R_A = 13P/32, R_B = 11P/16, R_C = −3P/32 (textbook result).
        let l = 10.0;
        let spec = BeamSpec {
            supports: vec![
                Support {
                    x_m: 0.0,
                    kind: SupportKind::Pinned,
                },
                Support {
                    x_m: l,
                    kind: SupportKind::Pinned,
                },
                Support {
                    x_m: 2.0 * l,
                    kind: SupportKind::Pinned,
                },
            ],
            ..BeamSpec::simply_supported(2.0 * l, 1e9, 1000.0, 0.03)
        };
        let b = Beam::new(&spec).unwrap();
        let p = 1000.0;
        let loads = [(l / 2.0, -p)];
        let ra = b.static_reaction(&loads, 0).unwrap();
        let rb = b.static_reaction(&loads, 10).unwrap();
        let rc = b.static_reaction(&loads, 20).unwrap();
        assert!((ra - 13.0 * p / 32.0).abs() < 1e-6 * p, "R_A {ra}");
        assert!((rb - 11.0 * p / 16.0).abs() < 1e-6 * p, "R_B {rb}");
        assert!((rc + 3.0 * p / 32.0).abs() < 1e-6 * p, "R_C {rc}");
    }

    #[test]
    fn support_off_mesh_is_named() {
        let spec = BeamSpec {
            supports: vec![Support {
                x_m: 3.3,
                kind: SupportKind::Pinned,
            }],
            ..BeamSpec::simply_supported(10.0, 1e9, 1000.0, 0.03)
        };
        let e = Beam::new(&spec).unwrap_err().to_string();
        assert!(e.contains("bridge.supports[0].x_m"), "{e}");
    }

    #[test]
    fn eq_8_5_round_trip() {
        let ei = ei_from_frequency(24.8, 18000.0, 5.1);
        assert!((fn_simply_supported(24.8, ei, 18000.0) - 5.1).abs() < 1e-12);
    }
}
