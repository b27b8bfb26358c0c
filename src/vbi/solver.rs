//! Coupled vehicle–bridge integration (thesis Section 3.4, Eq. 3.25–3.27) by Newmark-β,
//! average acceleration (γ = ½, β = ¼, unconditionally stable).
//!
//! The coupled unknowns are the bridge's free DOFs and every vehicle's DOFs. A tyre i at
//! `x_i(t)` compresses by `δ_i = N_i·q_b + r(x_i) − y_i` with rate
//! `δ̇_i = N_i·q̇_b + v·N_i′·q_b + v·r′(x_i) − ẏ_i` (the convective `v·N′` term of a moving
//! contact); the tyre force `P_i = W_i + k_t·δ_i + c_t·δ̇_i` pushes the axle up and the bridge
//! down through the Hermitian shape functions (`[H]{W_i + f_i}` of Eq. 3.1). Every step
//! solves, in acceleration form,
//!
//! `A·ü_{n+1} = F_{n+1} − C_{n+1}·v̂ − K_{n+1}·û`,  `A = M + γ·Δt·C_{n+1} + β·Δt²·K_{n+1}`,
//!
//! with the predictors `û = u_n + Δt·u̇_n + (½ − β)Δt²·ü_n`, `v̂ = u̇_n + (1 − γ)Δt·ü_n`.
//! Each tyre adds a rank-one term `g_i·w_iᵀ` to the otherwise constant
//! `A₀ = diag(A_bridge, A_vehicles)`, with `g_i = [N_iᵀ; −e_i]` and
//! `w_i = [κ_i·N_i + β·Δt²·c_t·v·N_i′; −κ_i·e_i]`, `κ_i = β·Δt²·k_t + γ·Δt·c_t`.
//!
//! [`Method::Fast`] pre-inverts `A₀` once and applies the Woodbury identity with the few
//! contacts each step; [`Method::Dense`] assembles the whole coupled matrix and factorises it
//! every step — the straightforward reference the fast path is tested against (1e-9).
//!
//! A crossing runs: vehicles start in static equilibrium on the road profile, off the
//! bridge, at rest relative to their static position; they run the approach alone, cross,
//! and the bridge keeps vibrating freely for `tail_s` after the last axle leaves.
//! Outputs are at midspan: deflection, velocity, acceleration, the total moment by element
//! equilibrium, and the static moment of the static axle loads at the same positions
//! (static FE solution); DAF by Eq. 1.1 at the instant of maximum total moment.

use super::beam::Beam;
use super::road::RoadProfile;
use super::vehicle::Vehicle;
use super::VbiError;
use nalgebra::{DMatrix, DVector};
use serde::{Deserialize, Serialize};

const GAMMA: f64 = 0.5;
const BETA: f64 = 0.25;

/// Linear solver used each step.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize, Default)]
#[serde(rename_all = "snake_case")]
pub enum Method {
    /// Pre-inverted constant blocks + Woodbury update for the contacts.
    #[default]
    Fast,
    /// Assemble and LU-factorise the whole coupled matrix every step (reference).
    Dense,
}

/// A vehicle and how it moves.
#[derive(Debug, Clone)]
pub struct VehicleOnRoad {
    /// The assembled vehicle.
    pub vehicle: Vehicle,
    /// Position of axle 1 at t = 0, m (negative: before the bridge).
    pub x_front_0_m: f64,
    /// Speed at t = 0, m/s.
    pub speed_mps: f64,
    /// Constant acceleration, m/s² (0: constant speed).
    pub accel_mps2: f64,
}

impl VehicleOnRoad {
    /// Position of axle 1 at time t, m.
    pub fn x_front(&self, t: f64) -> f64 {
        self.x_front_0_m + self.speed_mps * t + 0.5 * self.accel_mps2 * t * t
    }
    /// Speed at time t, m/s.
    pub fn speed(&self, t: f64) -> f64 {
        self.speed_mps + self.accel_mps2 * t
    }
    /// First time axle 1 reaches `x`, s.
    pub fn time_at(&self, x: f64) -> Option<f64> {
        let d = x - self.x_front_0_m;
        if d <= 0.0 {
            return Some(0.0);
        }
        let (v, a) = (self.speed_mps, self.accel_mps2);
        if a.abs() < 1e-12 {
            return (v > 0.0).then(|| d / v);
        }
        let disc = v * v + 2.0 * a * d;
        (disc >= 0.0).then(|| (-v + disc.sqrt()) / a)
    }
}

/// State of the bridge's free DOFs (to chain crossings).
#[derive(Debug, Clone, PartialEq)]
pub struct BridgeState {
    /// Displacements.
    pub u: Vec<f64>,
    /// Velocities.
    pub v: Vec<f64>,
    /// Accelerations.
    pub a: Vec<f64>,
}

/// Integration and output options.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct SolverOptions {
    /// Time step, s.
    pub dt_s: f64,
    /// Free vibration kept after the last axle leaves, s.
    pub tail_s: f64,
    /// Linear solver.
    #[serde(default)]
    pub method: Method,
    /// Record every tyre force.
    #[serde(default)]
    pub record_contacts: bool,
    /// Record every vehicle DOF.
    #[serde(default)]
    pub record_vehicle: bool,
    /// Extra points where the deflection is recorded, m.
    #[serde(default)]
    pub probes_m: Vec<f64>,
}

impl Default for SolverOptions {
    fn default() -> Self {
        SolverOptions {
            dt_s: DEFAULT_DT_S,
            tail_s: 1.0,
            method: Method::Fast,
            record_contacts: false,
            record_vehicle: false,
            probes_m: vec![],
        }
    }
}

/// Largest default time step, s (passes the convergence test: halving it changes the BD7
/// benchmark DAF on 30 m by 0.02 %; see docs/vbi.md).
pub const DEFAULT_DT_S: f64 = 0.002;

/// Default time step for a crossing of `span_m` at `speed_mps`: at most [`DEFAULT_DT_S`] and
/// at most 1/400 of the span travelled per step. Short spans at high speed need the finer
/// step: on a 10 m span at 120 km/h, 2 ms moves the peak moment by 0.4 % against 1 ms.
pub fn auto_dt_s(span_m: f64, speed_mps: f64) -> f64 {
    if !(span_m > 0.0 && speed_mps > 0.0) {
        return DEFAULT_DT_S;
    }
    DEFAULT_DT_S.min(span_m / (400.0 * speed_mps))
}

/// Time histories of one simulation.
#[derive(Debug, Clone, PartialEq)]
pub struct CrossingResult {
    /// Time step, s.
    pub dt_s: f64,
    /// Midspan deflection, m (up positive).
    pub deflection_m: Vec<f64>,
    /// Midspan velocity, m/s.
    pub velocity_mps: Vec<f64>,
    /// Midspan acceleration, m/s².
    pub accel_mps2: Vec<f64>,
    /// Total sagging midspan moment, N·m.
    pub moment_nm: Vec<f64>,
    /// Static sagging midspan moment of the static axle loads at the same positions, N·m.
    pub static_moment_nm: Vec<f64>,
    /// Tyre forces per step, N (compression positive), when recorded.
    pub contact_forces_n: Vec<Vec<f64>>,
    /// Vehicle DOFs per step, when recorded.
    pub vehicle_dofs: Vec<Vec<f64>>,
    /// Deflection at each probe per step, m.
    pub probes_m: Vec<Vec<f64>>,
    /// Per vehicle: (step its first axle enters, step its last axle leaves).
    pub on_bridge_steps: Vec<(usize, usize)>,
    /// Bridge state after the last step.
    pub final_state: BridgeState,
}

/// The instant of maximum total moment and what Eq. 1.1 makes of it.
#[derive(Debug, Clone, Copy, PartialEq, Serialize)]
pub struct Peak {
    /// Step index.
    pub index: usize,
    /// Time, s.
    pub t_s: f64,
    /// Maximum total moment, N·m.
    pub total_moment_nm: f64,
    /// Static moment at that instant, N·m.
    pub static_moment_nm: f64,
    /// Eq. 1.1.
    pub daf: f64,
    /// Midspan acceleration at that instant ("corresponding acceleration"), m/s².
    pub accel_mps2: f64,
}

impl CrossingResult {
    /// Number of output samples (steps + 1).
    pub fn len(&self) -> usize {
        self.moment_nm.len()
    }
    /// True when nothing was computed.
    pub fn is_empty(&self) -> bool {
        self.moment_nm.is_empty()
    }
    /// Time of sample i, s.
    pub fn t(&self, i: usize) -> f64 {
        i as f64 * self.dt_s
    }
    /// Peak over samples `range`. The instant of maximum total moment is refined between
    /// samples by the parabola through the three samples around the largest one, and the
    /// static moment and acceleration are interpolated linearly at that instant: without
    /// it, Eq. 1.1 jumps by up to ~3 % on a 10 m span at 120 km/h when the sampled maximum
    /// moves by one step, because the static moment changes fast there (docs/vbi.md).
    pub fn peak_in(&self, range: std::ops::Range<usize>) -> Option<Peak> {
        let range = range.start.min(self.len())..range.end.min(self.len());
        let i = range
            .clone()
            .max_by(|&a, &b| self.moment_nm[a].total_cmp(&self.moment_nm[b]))?;
        let m = &self.moment_nm;
        let (mut frac, mut m_peak) = (0.0, m[i]);
        if i > range.start && i + 1 < range.end {
            let (a, b, c) = (m[i - 1], m[i], m[i + 1]);
            let den = a - 2.0 * b + c;
            if den < 0.0 {
                frac = (0.5 * (a - c) / den).clamp(-0.5, 0.5);
                m_peak = b - 0.25 * (a - c) * frac;
            }
        }
        let lerp = |x: &[f64]| -> f64 {
            if frac >= 0.0 {
                let j = (i + 1).min(x.len() - 1);
                x[i] + frac * (x[j] - x[i])
            } else {
                x[i] + (-frac) * (x[i - 1] - x[i])
            }
        };
        let st = lerp(&self.static_moment_nm);
        Some(Peak {
            index: i,
            t_s: (i as f64 + frac) * self.dt_s,
            total_moment_nm: m_peak,
            static_moment_nm: st,
            daf: m_peak / st,
            accel_mps2: lerp(&self.accel_mps2),
        })
    }
    /// Peak over the whole history.
    pub fn peak(&self) -> Option<Peak> {
        self.peak_in(0..self.len())
    }
    /// Maximum static moment, N·m.
    pub fn max_static_moment(&self) -> f64 {
        self.static_moment_nm
            .iter()
            .cloned()
            .fold(f64::NEG_INFINITY, f64::max)
    }
}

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

/// Simulate vehicles crossing a bridge on a road profile.
pub fn simulate(
    beam: &Beam,
    vehicles: &[VehicleOnRoad],
    road: &RoadProfile,
    opts: &SolverOptions,
    initial: Option<&BridgeState>,
) -> Result<CrossingResult, VbiError> {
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
    // Vehicles in static equilibrium on the profile: K_full q = Σ k_t r_i e_i, then
    // M ü₀ = Σ c_t ṙ_i e_i.
    for (j, vr) in vehicles.iter().enumerate() {
        let b = &blocks[j];
        if b.n == 0 {
            continue;
        }
        let kf = vr.vehicle.k_with_tyres();
        let mut f = DVector::zeros(b.n);
        let mut fd = DVector::zeros(b.n);
        for (c, kc) in contacts.iter().zip(&kin) {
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
            u[b.offset + d] = q[d];
            a[b.offset + d] = acc[d];
        }
    }

    let mid = beam.mid_w_dof();
    let mut out = CrossingResult {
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
    let mut forces: Vec<(f64, f64)> = Vec::with_capacity(contacts.len());
    let mut statics: Vec<(f64, f64)> = Vec::with_capacity(contacts.len());
    let record = |out: &mut CrossingResult,
                  u: &[f64],
                  v: &[f64],
                  a: &[f64],
                  kin: &[Kin],
                  forces: &mut Vec<(f64, f64)>,
                  statics: &mut Vec<(f64, f64)>| {
        let ub = &u[..nb];
        forces.clear();
        statics.clear();
        let mut tyre = Vec::new();
        for (c, k) in contacts.iter().zip(kin) {
            let p = tyre_force(c, k, u, v);
            if opts.record_contacts {
                tyre.push(p);
            }
            if k.on {
                forces.push((k.x, -p));
                statics.push((k.x, -c.w_n));
            }
        }
        let (w, wd, wdd) = match mid {
            Some(d) => (u[d], v[d], a[d]),
            None => (0.0, 0.0, 0.0),
        };
        out.deflection_m.push(w);
        out.velocity_mps.push(wd);
        out.accel_mps2.push(wdd);
        out.moment_nm
            .push(beam.midspan_moment(ub, &v[..nb], &a[..nb], forces));
        out.static_moment_nm
            .push(beam.static_midspan_moment(statics));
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
    };
    record(&mut out, &u, &v, &a, &kin, &mut forces, &mut statics);

    // Scratch.
    let mut uh = vec![0.0; ntot];
    let mut vh = vec![0.0; ntot];
    let mut rhs = vec![0.0; ntot];
    let mut y = vec![0.0; ntot];
    let mut bridge_at_rest = u[..nb]
        .iter()
        .chain(&v[..nb])
        .chain(&a[..nb])
        .all(|x| *x == 0.0);
    let dyn_contacts: Vec<usize> = (0..contacts.len())
        .filter(|&i| contacts[i].dof.is_some())
        .collect();
    let r = dyn_contacts.len();
    let mut z = vec![vec![0.0; ntot]; r];
    let mut w_b = vec![[0.0f64; 4]; r];
    let mut cap = DMatrix::<f64>::zeros(r, r);
    let mut vehicles_active = true;

    for step in 1..=n_steps {
        let t = step as f64 * dt;
        if vehicles_active && t > t_leave_all + dt {
            // Every axle has left: the vehicles no longer act on the bridge.
            vehicles_active = false;
        }
        for i in 0..ntot {
            uh[i] = u[i] + dt * v[i] + (0.5 - BETA) * dt * dt * a[i];
            vh[i] = v[i] + (1.0 - GAMMA) * dt * a[i];
        }
        if vehicles_active {
            kinematics(beam, vehicles, &contacts, road, t, &mut kin);
        } else {
            kin.iter_mut().for_each(|k| k.on = false);
        }
        let any_on = kin.iter().any(|k| k.on);
        if any_on {
            bridge_at_rest = false;
        }
        // rhs = F − C v̂ − K û.
        rhs.iter_mut().for_each(|x| *x = 0.0);
        if !bridge_at_rest {
            kb.matvec_sub(&uh[..nb], &mut rhs[..nb]);
            cb.matvec_sub(&vh[..nb], &mut rhs[..nb]);
        }
        if vehicles_active {
            for b in &blocks {
                let (us, vs) = (&uh[b.offset..b.offset + b.n], &vh[b.offset..b.offset + b.n]);
                for i in 0..b.n {
                    let kr = &b.k[i * b.n..(i + 1) * b.n];
                    let cr = &b.c[i * b.n..(i + 1) * b.n];
                    let s: f64 = (0..b.n).map(|j| kr[j] * us[j] + cr[j] * vs[j]).sum();
                    rhs[b.offset + i] -= s;
                }
            }
            for (c, k) in contacts.iter().zip(&kin) {
                let p = match c.dof {
                    Some(d) => {
                        let p = tyre_force(c, k, &uh, &vh) - c.w_n;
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
        // Solve A ü = rhs.
        match opts.method {
            Method::Dense if vehicles_active => {
                let mut am = DMatrix::<f64>::zeros(ntot, ntot);
                am.view_mut((0, 0), (nb, nb)).copy_from(&ab);
                for (j, vr) in vehicles.iter().enumerate() {
                    let b = &blocks[j];
                    let veh = &vr.vehicle;
                    let a0 = &veh.m + &veh.c * (GAMMA * dt) + &veh.k * (BETA * dt * dt);
                    am.view_mut((b.offset, b.offset), (b.n, b.n)).copy_from(&a0);
                }
                for (c, k) in contacts.iter().zip(&kin) {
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
                let sol =
                    am.lu()
                        .solve(&DVector::from_column_slice(&rhs))
                        .ok_or(VbiError::Singular {
                            what: format!("coupled system at step {step}"),
                        })?;
                y.copy_from_slice(sol.as_slice());
            }
            _ => {
                // y = A₀⁻¹ rhs (bridge block, then vehicle blocks).
                if bridge_at_rest {
                    y[..nb].iter_mut().for_each(|x| *x = 0.0);
                } else {
                    dense_matvec(&ab_inv, &rhs[..nb], &mut y[..nb]);
                }
                if !vehicles_active {
                    y[nb..].iter_mut().for_each(|x| *x = 0.0);
                } else if !any_on || r == 0 {
                    // All tyres on rigid ground: constant, decoupled vehicle blocks.
                    for b in &blocks {
                        block_matvec(&b.ag_inv, &rhs, &mut y, b.offset, b.n);
                    }
                } else {
                    for b in &blocks {
                        block_matvec(&b.a0_inv, &rhs, &mut y, b.offset, b.n);
                    }
                    // Woodbury: ü = y − Z (I + WᵀZ)⁻¹ Wᵀ y, Z = A₀⁻¹ G.
                    for (ri, &ci) in dyn_contacts.iter().enumerate() {
                        let c = &contacts[ci];
                        let k = &kin[ci];
                        let d = c.dof.unwrap_or(0);
                        let b = &blocks[c.vehicle];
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
                                w_b[ri][q] =
                                    c.kappa * k.n[q] + BETA * dt * dt * c.c_t * k.v * k.dn[q];
                            }
                        }
                        let dl = d - b.offset;
                        for row in 0..b.n {
                            zi[b.offset + row] = -b.a0_inv[row * b.n + dl];
                        }
                    }
                    for (ri, &ci) in dyn_contacts.iter().enumerate() {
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
                    for (ri, &ci) in dyn_contacts.iter().enumerate() {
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
                }
            }
        }
        // Update.
        let upto = if vehicles_active { ntot } else { nb };
        for i in 0..upto {
            a[i] = y[i];
            u[i] = uh[i] + BETA * dt * dt * y[i];
            v[i] = vh[i] + GAMMA * dt * y[i];
        }
        if bridge_at_rest {
            for i in 0..nb {
                u[i] = 0.0;
                v[i] = 0.0;
                a[i] = 0.0;
            }
        }
        record(&mut out, &u, &v, &a, &kin, &mut forces, &mut statics);
    }
    out.final_state = BridgeState {
        u: u[..nb].to_vec(),
        v: v[..nb].to_vec(),
        a: a[..nb].to_vec(),
    };
    Ok(out)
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

fn bandwidth(m: &DMatrix<f64>) -> usize {
    let mut bw = 0;
    for i in 0..m.nrows() {
        for j in 0..m.ncols() {
            if m[(i, j)] != 0.0 {
                bw = bw.max(i.abs_diff(j));
            }
        }
    }
    bw
}

/// A banded square matrix stored row by row: row i holds columns `lo(i)..lo(i)+len(i)`.
struct Band {
    lo: Vec<usize>,
    rows: Vec<Vec<f64>>,
}

impl Band {
    fn new(m: &DMatrix<f64>, bw: usize) -> Band {
        let n = m.nrows();
        let mut lo = Vec::with_capacity(n);
        let mut rows = Vec::with_capacity(n);
        for i in 0..n {
            let l = i.saturating_sub(bw);
            let h = (i + bw + 1).min(n);
            lo.push(l);
            rows.push((l..h).map(|j| m[(i, j)]).collect());
        }
        Band { lo, rows }
    }

    /// out −= M x.
    fn matvec_sub(&self, x: &[f64], out: &mut [f64]) {
        for (i, (row, &l)) in self.rows.iter().zip(&self.lo).enumerate() {
            let s: f64 = row
                .iter()
                .zip(&x[l..l + row.len()])
                .map(|(a, b)| a * b)
                .sum();
            out[i] -= s;
        }
    }
}

/// out = M x for a square column-major matrix stored as a slice.
fn dense_matvec(m: &[f64], x: &[f64], out: &mut [f64]) {
    let n = x.len();
    out.iter_mut().for_each(|o| *o = 0.0);
    for (j, &xj) in x.iter().enumerate() {
        if xj == 0.0 {
            continue;
        }
        let col = &m[j * n..(j + 1) * n];
        for (o, &mij) in out.iter_mut().zip(col) {
            *o += mij * xj;
        }
    }
}

/// out[off..off+n] = M x[off..off+n] for a row-major n×n slice.
fn block_matvec(m: &[f64], x: &[f64], out: &mut [f64], off: usize, n: usize) {
    let xs = &x[off..off + n];
    for i in 0..n {
        let row = &m[i * n..(i + 1) * n];
        out[off + i] = row.iter().zip(xs).map(|(a, b)| a * b).sum();
    }
}

fn row_major(m: &DMatrix<f64>) -> Vec<f64> {
    m.transpose().as_slice().to_vec()
}
