//! The coupled integration of one crossing (thesis Section 3.4, Eq. 3.25–3.27; the method
//! is described in [`super`]): [`simulate`] assembles a [`Crossing`] once — the constant
//! vehicle and bridge blocks, the initial state — puts the vehicles in static equilibrium,
//! then steps it (predictors, contact kinematics, right-hand side, the solve for ü by
//! Woodbury or the dense reference, the Newmark update, the record) and finishes it.

use super::band::{bandwidth, block_matvec, dense_matvec, row_major, Band};
use super::types::{BridgeState, CrossingResult, Method, SolverOptions, VehicleOnRoad};
use crate::vbi::beam::Beam;
use crate::vbi::road::RoadProfile;
use crate::vbi::VbiError;
use nalgebra::{DMatrix, DVector};

/// Newmark-β, average acceleration.
const GAMMA: f64 = 0.5;
const BETA: f64 = 0.25;

struct VehBlock {
    offset: usize,
    n: usize,
    m: DMatrix<f64>,
    /// Suspension K and C, row-major.
    k: Vec<f64>,
    c: Vec<f64>,
    /// (M + γΔtC + βΔt²K)⁻¹ without tyres, row-major.
    a0_inv: Vec<f64>,
    /// The same with every tyre on rigid ground, row-major.
    ag_inv: Vec<f64>,
}

#[derive(Clone, Copy)]
struct RtContact {
    vehicle: usize,
    s_m: f64,
    /// Global index in the coupled vector.
    dof: Option<usize>,
    k_t: f64,
    c_t: f64,
    w_n: f64,
    kappa: f64,
}

/// Where a contact is this step.
#[derive(Clone, Copy, Default)]
struct Kin {
    x: f64,
    v: f64,
    r: f64,
    rdot: f64,
    on: bool,
    dofs: [usize; 4],
    valid: [bool; 4],
    n: [f64; 4],
    dn: [f64; 4],
}

/// The unloaded bridge in its modal coordinates (issue 18). While no axle is on the bridge
/// it is uncoupled and linear with Rayleigh damping, so Newmark's step splits into one
/// scalar recurrence per mode (`φᵀMφ = 1`, `K` and `C` = αM + βK diagonal) — the same
/// method, exact to rounding, at a fraction of the dense `A⁻¹` product. All modes are kept;
/// the state is projected in (`q = ΦᵀM u`) when the bridge becomes free and back
/// (`u = Φ q`) when an axle arrives or the crossing ends.
struct FreeModes {
    /// ΦᵀM (Φ itself is the beam's [`Beam::modes`]).
    proj: DMatrix<f64>,
    omega2: Vec<f64>,
    damping: Vec<f64>,
    /// Midspan moment of each mode's displacement, velocity and acceleration.
    lu: Vec<f64>,
    lv: Vec<f64>,
    la: Vec<f64>,
    /// Φ's midspan row.
    mid: Vec<f64>,
    q: Vec<f64>,
    qd: Vec<f64>,
    qdd: Vec<f64>,
    /// The bridge is stepped here now (the physical `u[..nb]` is stale meanwhile).
    active: bool,
}

impl FreeModes {
    /// From the beam's modes (all of them: the projection is then exact).
    fn new(beam: &Beam) -> FreeModes {
        let (omegas, phi) = (&beam.omegas, &beam.modes);
        let n = beam.n_free;
        let (alpha, beta) = beam.rayleigh;
        let z = vec![0.0; n];
        let (mut lu, mut lv, mut la) = (vec![0.0; n], vec![0.0; n], vec![0.0; n]);
        for j in 0..n {
            let col: Vec<f64> = phi.column(j).iter().copied().collect();
            lu[j] = beam.midspan_moment(&col, &z, &z, &[]);
            lv[j] = beam.midspan_moment(&z, &col, &z, &[]);
            la[j] = beam.midspan_moment(&z, &z, &col, &[]);
        }
        let mid = match beam.mid_w_dof() {
            Some(d) => phi.row(d).iter().copied().collect(),
            None => vec![0.0; n],
        };
        let omega2: Vec<f64> = omegas.iter().map(|w| w * w).collect();
        FreeModes {
            proj: phi.transpose() * &beam.m,
            damping: omega2.iter().map(|w2| alpha + beta * w2).collect(),
            omega2,
            lu,
            lv,
            la,
            mid,
            q: vec![0.0; n],
            qd: vec![0.0; n],
            qdd: vec![0.0; n],
            active: false,
        }
    }

    fn enter(&mut self, u: &[f64], v: &[f64], a: &[f64]) {
        let p = |x: &[f64]| {
            (&self.proj * DVector::from_column_slice(x))
                .as_slice()
                .to_vec()
        };
        self.q = p(u);
        self.qd = p(v);
        self.qdd = p(a);
        self.active = true;
    }

    /// Back to the physical DOFs through `phi`, the beam's modes.
    fn leave(&mut self, phi: &DMatrix<f64>, u: &mut [f64], v: &mut [f64], a: &mut [f64]) {
        let back = |q: &[f64], out: &mut [f64]| {
            out.copy_from_slice((phi * DVector::from_column_slice(q)).as_slice())
        };
        back(&self.q, u);
        back(&self.qd, v);
        back(&self.qdd, a);
        self.active = false;
    }

    /// One Newmark step of every mode, unloaded.
    fn step(&mut self, dt: f64) {
        for j in 0..self.q.len() {
            let (k, c) = (self.omega2[j], self.damping[j]);
            let (q, qd, qdd) = (self.q[j], self.qd[j], self.qdd[j]);
            let qh = q + dt * qd + (0.5 - BETA) * dt * dt * qdd;
            let vh = qd + (1.0 - GAMMA) * dt * qdd;
            let acc = (-k * qh - c * vh) / (1.0 + GAMMA * dt * c + BETA * dt * dt * k);
            self.qdd[j] = acc;
            self.q[j] = qh + BETA * dt * dt * acc;
            self.qd[j] = vh + GAMMA * dt * acc;
        }
    }

    fn dot(a: &[f64], b: &[f64]) -> f64 {
        a.iter().zip(b).map(|(x, y)| x * y).sum()
    }

    /// Midspan deflection, velocity and acceleration.
    fn midspan(&self) -> (f64, f64, f64) {
        (
            Self::dot(&self.mid, &self.q),
            Self::dot(&self.mid, &self.qd),
            Self::dot(&self.mid, &self.qdd),
        )
    }

    /// Midspan moment (unloaded: the recovery is linear in the state).
    fn moment(&self) -> f64 {
        Self::dot(&self.lu, &self.q)
            + Self::dot(&self.lv, &self.qd)
            + Self::dot(&self.la, &self.qdd)
    }

    /// `½uᵀKu + ½u̇ᵀMu̇`.
    fn energy(&self) -> f64 {
        (0..self.q.len())
            .map(|j| 0.5 * (self.omega2[j] * self.q[j] * self.q[j] + self.qd[j] * self.qd[j]))
            .sum()
    }
}

/// Simulate vehicles crossing a bridge on a road profile: [`Crossing::assemble`], the
/// vehicles' static equilibrium, one [`Crossing::step`] per time step, [`Crossing::finish`].
pub fn simulate(
    beam: &Beam,
    vehicles: &[VehicleOnRoad],
    road: &RoadProfile,
    opts: &SolverOptions,
    initial: Option<&BridgeState>,
) -> Result<CrossingResult, VbiError> {
    let mut c = Crossing::assemble(beam, vehicles, road, opts, initial)?;
    c.static_equilibrium()?;
    c.record();
    for step in 1..=c.n_steps {
        c.step(step)?;
        if c.peak_settled(step) {
            break;
        }
    }
    Ok(c.finish())
}

/// One crossing in progress: the constant blocks of the coupled system, the state, the
/// scratch of a step and the histories recorded so far.
struct Crossing<'a> {
    beam: &'a Beam,
    vehicles: &'a [VehicleOnRoad],
    road: &'a RoadProfile,
    opts: &'a SolverOptions,
    dt: f64,
    /// Bridge free DOFs; the vehicles' follow from `nb` on, `ntot` in all.
    nb: usize,
    ntot: usize,
    n_steps: usize,
    /// Time the last axle of the last vehicle leaves the bridge, s.
    t_leave_all: f64,
    blocks: Vec<VehBlock>,
    contacts: Vec<RtContact>,
    /// Bridge `A = M + γΔtC + βΔt²K`, its inverse (row-major), and K and C banded.
    ab: DMatrix<f64>,
    ab_inv: Vec<f64>,
    kb: Band,
    cb: Band,
    mid: Option<usize>,
    u: Vec<f64>,
    v: Vec<f64>,
    a: Vec<f64>,
    kin: Vec<Kin>,
    // Scratch of a step.
    uh: Vec<f64>,
    vh: Vec<f64>,
    rhs: Vec<f64>,
    y: Vec<f64>,
    forces: Vec<(f64, f64)>,
    statics: Vec<(f64, f64)>,
    /// Contacts with a tyre DOF (the rank-one terms of the Woodbury update).
    dyn_contacts: Vec<usize>,
    z: Vec<Vec<f64>>,
    w_b: Vec<[f64; 4]>,
    cap: DMatrix<f64>,
    /// The bridge is exactly at rest and unloaded: it is not integrated (held at 0).
    bridge_at_rest: bool,
    /// Some axle is still to leave the bridge: the vehicles act on it.
    vehicles_active: bool,
    /// [`SolverOptions::stop_when_peak_settled`]: the bound of the free vibration's moment.
    tail_bound: Option<TailBound>,
    /// Largest total moment recorded so far and its sample.
    max_moment: (f64, usize),
    /// Consecutive steps without any load from the vehicles.
    unloaded_steps: usize,
    /// The free bridge's modal stepping ([`FreeModes`]); `None` where it does not apply
    /// (the dense reference, probes).
    free: Option<FreeModes>,
    out: CrossingResult,
}

/// The bound on the midspan moment of the unloaded bridge: with no load, Newmark's average
/// acceleration satisfies `M ü + C u̇ + K u = 0` at every step and changes the energy
/// `E = ½uᵀKu + ½u̇ᵀMu̇` by `−Δt/4 (u̇ₙ + u̇ₙ₊₁)ᵀ C (u̇ₙ + u̇ₙ₊₁) ≤ 0`; the moment recovery
/// is linear, `m = gᵀu + hᵀu̇` once `ü = −M⁻¹(C u̇ + K u)` is substituted, so every later
/// `|m| ≤ √(2E)·√(gᵀK⁻¹g + hᵀM⁻¹h)`.
struct TailBound {
    /// `√(gᵀK⁻¹g + hᵀM⁻¹h)`.
    per_sqrt_energy: f64,
    mb: Band,
}

impl TailBound {
    fn new(beam: &Beam) -> Option<TailBound> {
        let nb = beam.n_free;
        let z = vec![0.0; nb];
        // The recovery's coefficients on u, u̇ and ü, by unit vectors (it is linear).
        let coef = |which: usize| -> DVector<f64> {
            DVector::from_fn(nb, |i, _| {
                let mut e = vec![0.0; nb];
                e[i] = 1.0;
                match which {
                    0 => beam.midspan_moment(&e, &z, &z, &[]),
                    1 => beam.midspan_moment(&z, &e, &z, &[]),
                    _ => beam.midspan_moment(&z, &z, &e, &[]),
                }
            })
        };
        let (gu, gv, ga) = (coef(0), coef(1), coef(2));
        let mchol = beam.m.clone().cholesky()?;
        let kchol = beam.k.clone().cholesky()?;
        let p = mchol.solve(&ga);
        let g = gu - &beam.k * &p;
        let h = gv - &beam.c * &p;
        let q = g.dot(&kchol.solve(&g)) + h.dot(&mchol.solve(&h));
        Some(TailBound {
            per_sqrt_energy: q.max(0.0).sqrt(),
            mb: Band::new(&beam.m, bandwidth(&beam.m)),
        })
    }

    /// The largest |midspan moment| of any later step of the unloaded bridge in state (u, u̇).
    fn bound(&self, kb: &Band, u: &[f64], v: &[f64]) -> f64 {
        let energy = 0.5 * kb.quad(u) + 0.5 * self.mb.quad(v);
        (2.0 * energy.max(0.0)).sqrt() * self.per_sqrt_energy
    }
}

impl<'a> Crossing<'a> {
    /// Checks the inputs, finds the horizon, builds the constant vehicle and bridge blocks
    /// and the initial state (vehicles not yet in equilibrium).
    fn assemble(
        beam: &'a Beam,
        vehicles: &'a [VehicleOnRoad],
        road: &'a RoadProfile,
        opts: &'a SolverOptions,
        initial: Option<&BridgeState>,
    ) -> Result<Self, VbiError> {
        let dt = opts.dt_s;
        if !(dt.is_finite() && dt > 0.0 && dt <= 0.05) {
            return Err(VbiError::Parameter {
                key: "solver.dt_s".into(),
                why: format!("must be in (0, 0.05] s, got {dt}"),
            });
        }
        if !(opts.tail_s.is_finite() && opts.tail_s >= 0.0) {
            return Err(VbiError::Parameter {
                key: "solver.tail_s".into(),
                why: format!("must be >= 0, got {}", opts.tail_s),
            });
        }
        let len = beam.spec.length_m;
        // Horizon: every vehicle's last axle off the bridge, plus the tail.
        let mut t_leave_all: f64 = 0.0;
        let mut leave_times = Vec::with_capacity(vehicles.len());
        let mut enter_times = Vec::with_capacity(vehicles.len());
        for (j, vr) in vehicles.iter().enumerate() {
            if !(vr.speed_mps.is_finite() && vr.speed_mps > 0.0) {
                return Err(VbiError::Parameter {
                    key: format!("vehicles[{j}].speed"),
                    why: format!("must be > 0, got {} m/s", vr.speed_mps),
                });
            }
            if vr.x_front_0_m > 0.0 {
                return Err(VbiError::Parameter {
                    key: format!("vehicles[{j}].x_front_0_m"),
                    why: format!(
                        "vehicles start off the bridge (x <= 0), got {}",
                        vr.x_front_0_m
                    ),
                });
            }
            let length = vr.vehicle.spec.length_m();
            let t_leave = vr
                .time_at(len + length)
                .ok_or_else(|| VbiError::Parameter {
                    key: format!("vehicles[{j}].accel"),
                    why: "the vehicle stops before it has crossed the bridge".into(),
                })?;
            leave_times.push(t_leave);
            enter_times.push(vr.time_at(0.0).unwrap_or(0.0));
            t_leave_all = t_leave_all.max(t_leave);
        }
        let n_steps = ((t_leave_all + opts.tail_s) / dt).ceil() as usize;
        let nb = beam.n_free;

        // Vehicle blocks.
        let mut blocks = Vec::with_capacity(vehicles.len());
        let mut contacts = Vec::new();
        let mut nv = 0;
        for (j, vr) in vehicles.iter().enumerate() {
            let v = &vr.vehicle;
            let n = v.n_dof;
            let a0 = &v.m + &v.c * (GAMMA * dt) + &v.k * (BETA * dt * dt);
            let mut ag = a0.clone();
            for ct in &v.contacts {
                let kappa = BETA * dt * dt * ct.k_t + GAMMA * dt * ct.c_t;
                if let Some(d) = ct.dof {
                    ag[(d, d)] += kappa;
                }
                contacts.push(RtContact {
                    vehicle: j,
                    s_m: ct.s_m,
                    dof: ct.dof.map(|d| nb + nv + d),
                    k_t: ct.k_t,
                    c_t: ct.c_t,
                    w_n: ct.static_load_n,
                    kappa,
                });
            }
            let inv = |a: DMatrix<f64>, what: &str| {
                if a.nrows() == 0 {
                    return Ok(a);
                }
                a.try_inverse().ok_or(VbiError::Singular {
                    what: format!("vehicle {j} {what}"),
                })
            };
            blocks.push(VehBlock {
                offset: nb + nv,
                n,
                m: v.m.clone(),
                c: row_major(&v.c),
                k: row_major(&v.k),
                a0_inv: row_major(&inv(a0, "effective mass")?),
                ag_inv: row_major(&inv(ag, "effective mass with tyres")?),
            });
            nv += n;
        }
        let ntot = nb + nv;

        // Bridge blocks.
        let ab = &beam.m + &beam.c * (GAMMA * dt) + &beam.k * (BETA * dt * dt);
        let ab_inv = ab
            .clone()
            .cholesky()
            .ok_or(VbiError::Singular {
                what: "bridge effective mass".into(),
            })?
            .inverse();
        let band = bandwidth(&beam.k).max(bandwidth(&beam.c));
        let kb = Band::new(&beam.k, band);
        let cb = Band::new(&beam.c, band);
        let ab_inv = ab_inv.as_slice().to_vec();

        // Initial state.
        let mut u = vec![0.0; ntot];
        let mut v = vec![0.0; ntot];
        let mut a = vec![0.0; ntot];
        if let Some(s) = initial {
            if s.u.len() != nb || s.v.len() != nb || s.a.len() != nb {
                return Err(VbiError::Parameter {
                    key: "initial bridge state".into(),
                    why: format!("expected {nb} DOFs, got {}", s.u.len()),
                });
            }
            u[..nb].copy_from_slice(&s.u);
            v[..nb].copy_from_slice(&s.v);
            a[..nb].copy_from_slice(&s.a);
        }
        let mut kin = vec![Kin::default(); contacts.len()];
        kinematics(beam, vehicles, &contacts, road, 0.0, &mut kin);
        if kin.iter().any(|k| k.on) {
            return Err(VbiError::Parameter {
                key: "vehicles".into(),
                why: "an axle is on the bridge at t = 0; start vehicles before the bridge".into(),
            });
        }

        let out = CrossingResult {
            dt_s: dt,
            deflection_m: Vec::with_capacity(n_steps + 1),
            velocity_mps: Vec::with_capacity(n_steps + 1),
            accel_mps2: Vec::with_capacity(n_steps + 1),
            moment_nm: Vec::with_capacity(n_steps + 1),
            static_moment_nm: Vec::with_capacity(n_steps + 1),
            contact_forces_n: vec![],
            vehicle_dofs: vec![],
            probes_m: vec![],
            on_bridge_steps: enter_times
                .iter()
                .zip(&leave_times)
                .map(|(e, l)| ((e / dt).ceil() as usize, (l / dt).floor() as usize))
                .collect(),
            final_state: BridgeState {
                u: vec![],
                v: vec![],
                a: vec![],
            },
        };
        let dyn_contacts: Vec<usize> = (0..contacts.len())
            .filter(|&i| contacts[i].dof.is_some())
            .collect();
        let r = dyn_contacts.len();
        Ok(Crossing {
            beam,
            vehicles,
            road,
            opts,
            dt,
            nb,
            ntot,
            n_steps,
            t_leave_all,
            forces: Vec::with_capacity(contacts.len()),
            statics: Vec::with_capacity(contacts.len()),
            blocks,
            contacts,
            ab,
            ab_inv,
            kb,
            cb,
            mid: beam.mid_w_dof(),
            u,
            v,
            a,
            kin,
            uh: vec![0.0; ntot],
            vh: vec![0.0; ntot],
            rhs: vec![0.0; ntot],
            y: vec![0.0; ntot],
            dyn_contacts,
            z: vec![vec![0.0; ntot]; r],
            w_b: vec![[0.0f64; 4]; r],
            cap: DMatrix::<f64>::zeros(r, r),
            bridge_at_rest: false,
            vehicles_active: true,
            tail_bound: if opts.stop_when_peak_settled {
                Some(TailBound::new(beam).ok_or(VbiError::Singular {
                    what: "bridge mass or stiffness (tail bound)".into(),
                })?)
            } else {
                None
            },
            max_moment: (f64::NEG_INFINITY, 0),
            unloaded_steps: 0,
            free: (opts.method == Method::Fast && opts.probes_m.is_empty())
                .then(|| FreeModes::new(beam)),
            out,
        })
    }

    /// Vehicles in static equilibrium on the profile: `K_full q = Σ k_t r_i e_i`, then
    /// `M ü₀ = Σ c_t ṙ_i e_i`. Decides whether the bridge starts at rest.
    fn static_equilibrium(&mut self) -> Result<(), VbiError> {
        for (j, vr) in self.vehicles.iter().enumerate() {
            let b = &self.blocks[j];
            if b.n == 0 {
                continue;
            }
            let kf = vr.vehicle.k_with_tyres();
            let mut f = DVector::zeros(b.n);
            let mut fd = DVector::zeros(b.n);
            for (c, kc) in self.contacts.iter().zip(&self.kin) {
                if c.vehicle != j {
                    continue;
                }
                if let Some(d) = c.dof {
                    f[d - b.offset] += c.k_t * kc.r;
                    fd[d - b.offset] += c.c_t * kc.rdot;
                }
            }
            let q = kf.lu().solve(&f).ok_or(VbiError::Singular {
                what: format!("vehicle {j} static stiffness"),
            })?;
            let acc = b.m.clone().lu().solve(&fd).ok_or(VbiError::Singular {
                what: format!("vehicle {j} mass"),
            })?;
            for d in 0..b.n {
                self.u[b.offset + d] = q[d];
                self.a[b.offset + d] = acc[d];
            }
        }
        let nb = self.nb;
        self.bridge_at_rest = self.u[..nb]
            .iter()
            .chain(&self.v[..nb])
            .chain(&self.a[..nb])
            .all(|x| *x == 0.0);
        Ok(())
    }

    /// [`SolverOptions::stop_when_peak_settled`]: after two unloaded steps, no later sample
    /// can exceed the largest total moment so far, and the sample after it is recorded (the
    /// peak's refinement reads it).
    fn peak_settled(&self, step: usize) -> bool {
        let Some(tb) = &self.tail_bound else {
            return false;
        };
        let (m_max, i_max) = self.max_moment;
        if self.unloaded_steps < 2 || i_max >= step {
            return false;
        }
        let nb = self.nb;
        let bound = match &self.free {
            Some(f) if f.active => (2.0 * f.energy()).sqrt() * tb.per_sqrt_energy,
            _ => tb.bound(&self.kb, &self.u[..nb], &self.v[..nb]),
        };
        // 1e-9: rounding can grow the energy by ~1e-16 a step.
        bound * (1.0 + 1e-9) < m_max
    }

    /// Records the outputs of the current state.
    fn record(&mut self) {
        let (beam, opts, nb) = (self.beam, self.opts, self.nb);
        let (u, v, a) = (&self.u, &self.v, &self.a);
        let ub = &u[..nb];
        self.forces.clear();
        self.statics.clear();
        let mut tyre = Vec::new();
        for (c, k) in self.contacts.iter().zip(&self.kin) {
            if !(k.on || opts.record_contacts) {
                continue;
            }
            let p = tyre_force(c, k, u, v);
            if opts.record_contacts {
                tyre.push(p);
            }
            if k.on {
                self.forces.push((k.x, -p));
                self.statics.push((k.x, -c.w_n));
            }
        }
        let free = self.free.as_ref().filter(|f| f.active);
        let (w, wd, wdd) = match (free, self.mid) {
            (Some(f), _) => f.midspan(),
            (None, Some(d)) => (u[d], v[d], a[d]),
            (None, None) => (0.0, 0.0, 0.0),
        };
        if self.forces.is_empty() {
            self.unloaded_steps += 1;
        } else {
            self.unloaded_steps = 0;
        }
        let (moment, static_moment) = if self.bridge_at_rest && self.forces.is_empty() {
            // What the recovery gives for a bridge at rest and unloaded, without the work.
            (0.0, 0.0)
        } else if let Some(f) = free {
            (f.moment(), 0.0)
        } else {
            (
                beam.midspan_moment(ub, &v[..nb], &a[..nb], &self.forces),
                beam.static_midspan_moment(&self.statics),
            )
        };
        let out = &mut self.out;
        if moment >= self.max_moment.0 {
            self.max_moment = (moment, out.moment_nm.len());
        }
        out.deflection_m.push(w);
        out.velocity_mps.push(wd);
        out.accel_mps2.push(wdd);
        out.moment_nm.push(moment);
        out.static_moment_nm.push(static_moment);
        if opts.record_contacts {
            out.contact_forces_n.push(tyre);
        }
        if opts.record_vehicle {
            out.vehicle_dofs.push(u[nb..].to_vec());
        }
        if !opts.probes_m.is_empty() {
            out.probes_m.push(
                opts.probes_m
                    .iter()
                    .map(|&x| beam.deflection_at(ub, x))
                    .collect(),
            );
        }
    }

    /// Step `step` (time `step·Δt`): predictors, contact kinematics, the right-hand side,
    /// the solve for ü, the Newmark update and the record.
    fn step(&mut self, step: usize) -> Result<(), VbiError> {
        let (dt, nb, ntot) = (self.dt, self.nb, self.ntot);
        let t = step as f64 * dt;
        if self.vehicles_active && t > self.t_leave_all + dt {
            // Every axle has left: the vehicles no longer act on the bridge.
            self.vehicles_active = false;
        }
        if self.vehicles_active {
            kinematics(
                self.beam,
                self.vehicles,
                &self.contacts,
                self.road,
                t,
                &mut self.kin,
            );
        } else {
            self.kin.iter_mut().for_each(|k| k.on = false);
        }
        let any_on = self.kin.iter().any(|k| k.on);
        if any_on {
            self.bridge_at_rest = false;
        }
        // The free bridge is stepped in modal coordinates; an arriving axle couples it again.
        if let Some(f) = &mut self.free {
            if f.active && any_on {
                f.leave(
                    &self.beam.modes,
                    &mut self.u[..nb],
                    &mut self.v[..nb],
                    &mut self.a[..nb],
                );
            } else if !f.active && !any_on && !self.bridge_at_rest {
                f.enter(&self.u[..nb], &self.v[..nb], &self.a[..nb]);
            }
        }
        let modal = self.free.as_ref().is_some_and(|f| f.active);
        // A bridge at rest has zero predictors (they stay as they were set, 0). Zipped
        // slices, not indices: the loops vectorise (the same arithmetic).
        let from = if self.bridge_at_rest || modal { nb } else { 0 };
        let (u, v, a) = (
            &self.u[from..ntot],
            &self.v[from..ntot],
            &self.a[from..ntot],
        );
        for ((uh, vh), ((u, v), a)) in self.uh[from..ntot]
            .iter_mut()
            .zip(&mut self.vh[from..ntot])
            .zip(u.iter().zip(v).zip(a))
        {
            *uh = u + dt * v + (0.5 - BETA) * dt * dt * a;
            *vh = v + (1.0 - GAMMA) * dt * a;
        }
        self.assemble_rhs();
        // Solve A ü = rhs.
        match self.opts.method {
            Method::Dense if self.vehicles_active => self.solve_dense(step)?,
            _ => self.solve_fast(step, any_on)?,
        }
        // Update.
        let upto = if self.vehicles_active { ntot } else { nb };
        let (y, uh, vh) = (&self.y[..upto], &self.uh[..upto], &self.vh[..upto]);
        for ((u, v), ((a, y), (uh, vh))) in self.u[..upto]
            .iter_mut()
            .zip(&mut self.v[..upto])
            .zip(self.a[..upto].iter_mut().zip(y).zip(uh.iter().zip(vh)))
        {
            *a = *y;
            *u = uh + BETA * dt * dt * y;
            *v = vh + GAMMA * dt * y;
        }
        if self.bridge_at_rest {
            for i in 0..nb {
                self.u[i] = 0.0;
                self.v[i] = 0.0;
                self.a[i] = 0.0;
            }
        }
        if let Some(f) = self.free.as_mut().filter(|f| f.active) {
            f.step(dt);
        }
        self.record();
        Ok(())
    }

    /// The physical bridge is not stepped this step: at rest, or free in modal coordinates.
    fn bridge_idle(&self) -> bool {
        self.bridge_at_rest || self.free.as_ref().is_some_and(|f| f.active)
    }

    /// `rhs = F − C v̂ − K û` at the predictors.
    fn assemble_rhs(&mut self) {
        let nb = self.nb;
        let idle = self.bridge_idle();
        let (uh, vh, rhs) = (&self.uh, &self.vh, &mut self.rhs);
        rhs.iter_mut().for_each(|x| *x = 0.0);
        if !idle {
            self.kb.matvec_sub(&uh[..nb], &mut rhs[..nb]);
            self.cb.matvec_sub(&vh[..nb], &mut rhs[..nb]);
        }
        if self.vehicles_active {
            for b in &self.blocks {
                let (us, vs) = (&uh[b.offset..b.offset + b.n], &vh[b.offset..b.offset + b.n]);
                for i in 0..b.n {
                    let kr = &b.k[i * b.n..(i + 1) * b.n];
                    let cr = &b.c[i * b.n..(i + 1) * b.n];
                    let s: f64 = (0..b.n).map(|j| kr[j] * us[j] + cr[j] * vs[j]).sum();
                    rhs[b.offset + i] -= s;
                }
            }
            for (c, k) in self.contacts.iter().zip(&self.kin) {
                let p = match c.dof {
                    Some(d) => {
                        let p = tyre_force(c, k, uh, vh) - c.w_n;
                        rhs[d] += p;
                        p
                    }
                    None => 0.0,
                };
                if k.on {
                    for q in 0..4 {
                        if k.valid[q] {
                            rhs[k.dofs[q]] -= k.n[q] * (c.w_n + p);
                        }
                    }
                }
            }
        }
    }

    /// [`Method::Dense`]: the whole coupled matrix assembled and LU-factorised.
    fn solve_dense(&mut self, step: usize) -> Result<(), VbiError> {
        let (dt, nb, ntot) = (self.dt, self.nb, self.ntot);
        let mut am = DMatrix::<f64>::zeros(ntot, ntot);
        am.view_mut((0, 0), (nb, nb)).copy_from(&self.ab);
        for (j, vr) in self.vehicles.iter().enumerate() {
            let b = &self.blocks[j];
            let veh = &vr.vehicle;
            let a0 = &veh.m + &veh.c * (GAMMA * dt) + &veh.k * (BETA * dt * dt);
            am.view_mut((b.offset, b.offset), (b.n, b.n)).copy_from(&a0);
        }
        for (c, k) in self.contacts.iter().zip(&self.kin) {
            let Some(d) = c.dof else { continue };
            // g wᵀ with g = [Nᵀ; −e], w = [κN + βΔt²c_t v N′; −κ e].
            let mut g = vec![(d, -1.0)];
            let mut w = vec![(d, -c.kappa)];
            if k.on {
                for q in 0..4 {
                    if k.valid[q] {
                        g.push((k.dofs[q], k.n[q]));
                        w.push((
                            k.dofs[q],
                            c.kappa * k.n[q] + BETA * dt * dt * c.c_t * k.v * k.dn[q],
                        ));
                    }
                }
            }
            for &(gi, gv) in &g {
                for &(wj, wv) in &w {
                    am[(gi, wj)] += gv * wv;
                }
            }
        }
        let sol = am
            .lu()
            .solve(&DVector::from_column_slice(&self.rhs))
            .ok_or(VbiError::Singular {
                what: format!("coupled system at step {step}"),
            })?;
        self.y.copy_from_slice(sol.as_slice());
        Ok(())
    }

    /// [`Method::Fast`]: `y = A₀⁻¹ rhs` by blocks, then the Woodbury update for the
    /// contacts on the bridge.
    fn solve_fast(&mut self, step: usize, any_on: bool) -> Result<(), VbiError> {
        let (dt, nb) = (self.dt, self.nb);
        let r = self.dyn_contacts.len();
        let idle = self.bridge_idle();
        let (rhs, y) = (&self.rhs, &mut self.y);
        // y = A₀⁻¹ rhs (bridge block, then vehicle blocks).
        if idle {
            y[..nb].iter_mut().for_each(|x| *x = 0.0);
        } else {
            dense_matvec(&self.ab_inv, &rhs[..nb], &mut y[..nb]);
        }
        if !self.vehicles_active {
            y[nb..].iter_mut().for_each(|x| *x = 0.0);
            return Ok(());
        }
        if !any_on || r == 0 {
            // All tyres on rigid ground: constant, decoupled vehicle blocks.
            for b in &self.blocks {
                block_matvec(&b.ag_inv, rhs, y, b.offset, b.n);
            }
            return Ok(());
        }
        for b in &self.blocks {
            block_matvec(&b.a0_inv, rhs, y, b.offset, b.n);
        }
        // Woodbury: ü = y − Z (I + WᵀZ)⁻¹ Wᵀ y, Z = A₀⁻¹ G.
        let (contacts, kin, ab_inv) = (&self.contacts, &self.kin, &self.ab_inv);
        let (z, w_b, cap) = (&mut self.z, &mut self.w_b, &mut self.cap);
        for (ri, &ci) in self.dyn_contacts.iter().enumerate() {
            let c = &contacts[ci];
            let k = &kin[ci];
            let d = c.dof.unwrap_or(0);
            let b = &self.blocks[c.vehicle];
            let zi = &mut z[ri];
            zi.iter_mut().for_each(|x| *x = 0.0);
            w_b[ri] = [0.0; 4];
            if k.on {
                for q in 0..4 {
                    if !k.valid[q] {
                        continue;
                    }
                    let col = &ab_inv[k.dofs[q] * nb..(k.dofs[q] + 1) * nb];
                    let nq = k.n[q];
                    for (zr, &m) in zi[..nb].iter_mut().zip(col) {
                        *zr += nq * m;
                    }
                    w_b[ri][q] = c.kappa * k.n[q] + BETA * dt * dt * c.c_t * k.v * k.dn[q];
                }
            }
            let dl = d - b.offset;
            for row in 0..b.n {
                zi[b.offset + row] = -b.a0_inv[row * b.n + dl];
            }
        }
        for (ri, &ci) in self.dyn_contacts.iter().enumerate() {
            let c = &contacts[ci];
            let k = &kin[ci];
            let d = c.dof.unwrap_or(0);
            for rj in 0..r {
                let mut s = -c.kappa * z[rj][d];
                if k.on {
                    for q in 0..4 {
                        if k.valid[q] {
                            s += w_b[ri][q] * z[rj][k.dofs[q]];
                        }
                    }
                }
                cap[(ri, rj)] = s + if ri == rj { 1.0 } else { 0.0 };
            }
        }
        let mut wy = DVector::<f64>::zeros(r);
        for (ri, &ci) in self.dyn_contacts.iter().enumerate() {
            let c = &contacts[ci];
            let k = &kin[ci];
            let d = c.dof.unwrap_or(0);
            let mut s = -c.kappa * y[d];
            if k.on {
                for q in 0..4 {
                    if k.valid[q] {
                        s += w_b[ri][q] * y[k.dofs[q]];
                    }
                }
            }
            wy[ri] = s;
        }
        let sol = cap.clone().lu().solve(&wy).ok_or(VbiError::Singular {
            what: format!("contact capacitance at step {step}"),
        })?;
        for (rj, zj) in z.iter().enumerate() {
            let sj = sol[rj];
            if sj != 0.0 {
                for (yy, zz) in y.iter_mut().zip(zj) {
                    *yy -= zz * sj;
                }
            }
        }
        Ok(())
    }

    /// The histories and the final bridge state.
    fn finish(mut self) -> CrossingResult {
        let nb = self.nb;
        if let Some(f) = self.free.as_mut().filter(|f| f.active) {
            f.leave(
                &self.beam.modes,
                &mut self.u[..nb],
                &mut self.v[..nb],
                &mut self.a[..nb],
            );
        }
        self.out.final_state = BridgeState {
            u: self.u[..nb].to_vec(),
            v: self.v[..nb].to_vec(),
            a: self.a[..nb].to_vec(),
        };
        self.out
    }
}

/// Tyre force (compression positive, static load included) from a state.
fn tyre_force(c: &RtContact, k: &Kin, u: &[f64], v: &[f64]) -> f64 {
    let Some(d) = c.dof else { return c.w_n };
    let (mut wc, mut wcd) = (0.0, 0.0);
    if k.on {
        for q in 0..4 {
            if k.valid[q] {
                wc += k.n[q] * u[k.dofs[q]];
                wcd += k.n[q] * v[k.dofs[q]] + k.v * k.dn[q] * u[k.dofs[q]];
            }
        }
    }
    let delta = wc + k.r - u[d];
    let ddot = wcd + k.rdot - v[d];
    c.w_n + c.k_t * delta + c.c_t * ddot
}

fn kinematics(
    beam: &Beam,
    vehicles: &[VehicleOnRoad],
    contacts: &[RtContact],
    road: &RoadProfile,
    t: f64,
    out: &mut [Kin],
) {
    let len = beam.spec.length_m;
    for (c, k) in contacts.iter().zip(out.iter_mut()) {
        let vr = &vehicles[c.vehicle];
        let x = vr.x_front(t) - c.s_m;
        let v = vr.speed(t);
        let (r, slope) = road.at(x);
        *k = Kin {
            x,
            v,
            r,
            rdot: v * slope,
            ..Kin::default()
        };
        if x > 0.0 && x < len {
            if let Some(p) = beam.locate(x) {
                k.on = true;
                for q in 0..4 {
                    if let Some(d) = p.dofs[q] {
                        k.dofs[q] = d;
                        k.valid[q] = true;
                    }
                }
                k.n = p.n;
                k.dn = p.dn;
            }
        }
    }
}
