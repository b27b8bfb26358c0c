#![allow(clippy::needless_range_loop)]
//! The VBI solver against independent answers: closed-form moving-force series, an
//! independent modal model of a moving sprung mass, the dense reference path, mesh/step
//! convergence and the thesis's Section 6.4.1 experiment.

use daf::vbi::beam::{Beam, BeamSpec, G_MPS2};
use daf::vbi::road::{RoadClass, RoadProfile, RoadSpec};
use daf::vbi::samples::MovingForceSeries;
use daf::vbi::solver::{simulate, CrossingResult, Method, SolverOptions, VehicleOnRoad};
use daf::vbi::stock;
use daf::vbi::vehicle::{Vehicle, VehicleClass, VehicleSpec};
use std::f64::consts::PI;

fn on_road(spec: &VehicleSpec, speed_mps: f64, approach_m: f64) -> VehicleOnRoad {
    VehicleOnRoad {
        vehicle: Vehicle::new(spec).unwrap(),
        x_front_0_m: -approach_m,
        speed_mps,
        accel_mps2: 0.0,
    }
}

/// Midspan deflection of a simply supported beam under a constant force `p_n` (down)
/// moving at `c` from x = 0 at t = 0: the closed-form modal series of
/// [`MovingForceSeries`] (Frýba's with ζ = 0), up to 25 modes.
fn fryba_midspan(l: f64, ei: f64, mu: f64, rayleigh: (f64, f64), p_n: f64, c: f64, t: f64) -> f64 {
    MovingForceSeries {
        span_m: l,
        ei_nm2: ei,
        mass_per_m_kg: mu,
        rayleigh,
        force_n: p_n,
        speed_mps: c,
    }
    .midspan_deflection_m(t, 25)
}

#[test]
fn moving_force_matches_closed_form_series() {
    let (l, ei, mu): (f64, f64, f64) = (25.0, 4.9e10, 18358.0);
    let p = 100e3;
    let f1 = (PI / (2.0 * l * l)) * (ei / mu).sqrt();
    for zeta in [0.0, 0.03] {
        let beam = Beam::new(&BeamSpec::simply_supported(l, ei, mu, zeta)).unwrap();
        for alpha in [0.1, 0.3, 0.62] {
            let c = 2.0 * alpha * f1 * l;
            let veh = on_road(&VehicleSpec::moving_force(p), c, 0.0);
            let opts = SolverOptions {
                dt_s: (l / c) / 2000.0,
                tail_s: 0.5,
                ..SolverOptions::default()
            };
            let res = simulate(&beam, &[veh], &RoadProfile::smooth(), &opts, None).unwrap();
            let peak = res
                .deflection_m
                .iter()
                .cloned()
                .fold(0.0f64, |m, v| m.max(v.abs()));
            let mut worst = 0.0f64;
            for (i, w) in res.deflection_m.iter().enumerate() {
                let exact = fryba_midspan(l, ei, mu, beam.rayleigh, p, c, res.t(i));
                assert!(exact.is_finite() && w.is_finite(), "non-finite at step {i}");
                worst = worst.max((w - exact).abs());
            }
            eprintln!(
                "moving force: zeta {zeta}, alpha {alpha}: max deviation {:.4} % of peak",
                worst / peak * 100.0
            );
            assert!(
                worst <= 0.005 * peak,
                "zeta {zeta}, alpha {alpha}: max deviation {worst:e} m vs peak {peak:e} m"
            );
            if zeta == 0.0 && alpha == 0.62 {
                let stat = p * l.powi(3) / (48.0 * ei);
                let daf = peak / stat;
                eprintln!("moving force: undamped alpha 0.62 peak deflection / static = {daf:.3}");
                assert!(
                    (daf - 1.73).abs() < 0.03,
                    "peak deflection DAF {daf} (Frýba: ≈1.73)"
                );
            }
        }
    }
}

/// Independent model of a sprung mass on a simply supported beam: continuous-beam modes
/// (sin shapes), the tyre spring between the mass and the beam, RK4 at a small step.
fn sprung_mass_modal(
    l: f64,
    ei: f64,
    mu: f64,
    m: f64,
    k: f64,
    c: f64,
    t_end: f64,
) -> Vec<(f64, f64)> {
    let nm = 12;
    let om: Vec<f64> = (1..=nm)
        .map(|j| (j as f64 * PI / l).powi(2) * (ei / mu).sqrt())
        .collect();
    let w = m * G_MPS2;
    // state: q_1..q_n, qd_1..qd_n, y, yd (y from static equilibrium)
    let deriv = |t: f64, s: &[f64]| -> Vec<f64> {
        let x = c * t;
        let on = x > 0.0 && x < l;
        let phi: Vec<f64> = (1..=nm)
            .map(|j| {
                if on {
                    (j as f64 * PI * x / l).sin()
                } else {
                    0.0
                }
            })
            .collect();
        let wc: f64 = (0..nm).map(|j| phi[j] * s[j]).sum();
        let y = s[2 * nm];
        let p = if on {
            w + k * (wc - y)
        } else {
            w + k * (0.0 - y)
        };
        let mut d = vec![0.0; 2 * nm + 2];
        for j in 0..nm {
            d[j] = s[nm + j];
            d[nm + j] = -om[j] * om[j] * s[j] - 2.0 / (mu * l) * p * phi[j];
        }
        d[2 * nm] = s[2 * nm + 1];
        d[2 * nm + 1] = (p - w) / m;
        d
    };
    let h = 1e-5;
    let mut s = vec![0.0; 2 * nm + 2];
    let mut out = vec![];
    let mut t = 0.0;
    let steps = (t_end / h).round() as usize;
    for i in 0..=steps {
        if i % 10 == 0 {
            let mid: f64 = (0..nm)
                .map(|j| s[j] * ((j + 1) as f64 * PI / 2.0).sin())
                .sum();
            out.push((t, mid));
        }
        let k1 = deriv(t, &s);
        let s2: Vec<f64> = s.iter().zip(&k1).map(|(a, b)| a + 0.5 * h * b).collect();
        let k2 = deriv(t + 0.5 * h, &s2);
        let s3: Vec<f64> = s.iter().zip(&k2).map(|(a, b)| a + 0.5 * h * b).collect();
        let k3 = deriv(t + 0.5 * h, &s3);
        let s4: Vec<f64> = s.iter().zip(&k3).map(|(a, b)| a + h * b).collect();
        let k4 = deriv(t + h, &s4);
        for q in 0..s.len() {
            s[q] += h / 6.0 * (k1[q] + 2.0 * k2[q] + 2.0 * k3[q] + k4[q]);
        }
        t += h;
    }
    out
}

#[test]
fn sprung_mass_matches_independent_modal_solution() {
    let (l, ei, mu): (f64, f64, f64) = (25.0, 35e9 * 1.3901, 18358.0);
    let (m, k, c) = (5750.0, 1595e3, 25.0);
    let beam = Beam::new(&BeamSpec::simply_supported(l, ei, mu, 0.0)).unwrap();
    let veh = on_road(&VehicleSpec::mean(VehicleClass::SprungMass), c, 0.0);
    let opts = SolverOptions {
        dt_s: 1e-4,
        tail_s: 0.0,
        ..SolverOptions::default()
    };
    let res = simulate(&beam, &[veh], &RoadProfile::smooth(), &opts, None).unwrap();
    let fe_peak = res
        .deflection_m
        .iter()
        .cloned()
        .fold(0.0f64, |a, v| a.max(-v));
    let modal = sprung_mass_modal(l, ei, mu, m, k, c, l / c);
    let (t_ref, ref_peak) = modal
        .iter()
        .map(|&(t, w)| (t, -w))
        .fold((0.0, 0.0), |a, b| if b.1 > a.1 { b } else { a });
    let rel = (fe_peak - ref_peak).abs() / ref_peak;
    eprintln!(
        "sprung mass: FE peak {:.6} mm, modal {:.6} mm at {t_ref:.3} s (VBI-2D stored 0.418545 mm at 0.436 s), {:.3} %",
        fe_peak * 1e3,
        ref_peak * 1e3,
        rel * 100.0
    );
    assert!(rel < 0.002, "peak {fe_peak} vs modal {ref_peak}");
}

fn bd7_30m(method: Method, dt: f64, n_el: usize, seed: u64) -> CrossingResult {
    let b = stock::by_span(30.0).unwrap();
    let beam = Beam::new(&b.beam_spec().with_elements(n_el)).unwrap();
    let spec = VehicleSpec::mean(VehicleClass::Bd7);
    let veh = on_road(&spec, 80.0 / 3.6, 100.0);
    let road = RoadProfile::generate(&RoadSpec::iso(RoadClass::A), -130.0, 40.0, seed).unwrap();
    let opts = SolverOptions {
        dt_s: dt,
        tail_s: 1.0,
        method,
        ..SolverOptions::default()
    };
    simulate(&beam, &[veh], &road, &opts, None).unwrap()
}

fn max_rel_diff(a: &[f64], b: &[f64]) -> f64 {
    let scale = a.iter().cloned().fold(0.0f64, |m, v| m.max(v.abs()));
    a.iter()
        .zip(b)
        .map(|(x, y)| (x - y).abs())
        .fold(0.0f64, f64::max)
        / scale
}

#[test]
fn fast_path_equals_dense_reference() {
    let fast = bd7_30m(Method::Fast, 0.002, 20, 11);
    let dense = bd7_30m(Method::Dense, 0.002, 20, 11);
    assert_eq!(fast.len(), dense.len());
    for (name, a, b) in [
        ("deflection", &fast.deflection_m, &dense.deflection_m),
        ("accel", &fast.accel_mps2, &dense.accel_mps2),
        ("moment", &fast.moment_nm, &dense.moment_nm),
    ] {
        let d = max_rel_diff(a, b);
        assert!(d < 1e-9, "{name}: fast vs dense differ by {d:e} relative");
    }
}

#[test]
fn convergence_in_time_step_and_mesh() {
    let base = bd7_30m(Method::Fast, 0.002, 20, 5).peak().unwrap();
    let half_dt = bd7_30m(Method::Fast, 0.001, 20, 5).peak().unwrap();
    let fine = bd7_30m(Method::Fast, 0.002, 40, 5).peak().unwrap();
    eprintln!(
        "convergence: DAF {:.5} (dt 2 ms, 20 el), {:.5} (dt 1 ms), {:.5} (40 el)",
        base.daf, half_dt.daf, fine.daf
    );
    assert!((base.daf - half_dt.daf).abs() / base.daf < 1e-3);
    assert!((base.daf - fine.daf).abs() / base.daf < 1e-3);
}

#[test]
fn skipping_the_bridge_at_rest_changes_nothing() {
    // While no axle is on it and it is at rest, the solver does not integrate the bridge
    // (it holds it at exactly 0). That shortcut must be invisible: the same crossing with a
    // vanishing initial bridge state (1e-300 m on one DOF), which the solver integrates from
    // t = 0, gives the same histories to 1e-12 — on a rough road, so the vehicle is moving
    // on its approach, and with the free vibration after it has left.
    let beam = Beam::new(&stock::by_span(20.0).unwrap().beam_spec()).unwrap();
    let spec = VehicleSpec::mean(VehicleClass::Bd7);
    let veh = on_road(&spec, 20.0, 30.0);
    let road = RoadProfile::generate(&RoadSpec::iso(RoadClass::A), -60.0, 30.0, 3).unwrap();
    let opts = SolverOptions {
        record_vehicle: true,
        ..SolverOptions::default()
    };
    let skipped = simulate(&beam, std::slice::from_ref(&veh), &road, &opts, None).unwrap();
    let n = beam.n_free;
    let mut u = vec![0.0; n];
    u[n / 2] = 1e-300;
    let start = daf::vbi::solver::BridgeState {
        u,
        v: vec![0.0; n],
        a: vec![0.0; n],
    };
    let integrated = simulate(&beam, &[veh], &road, &opts, Some(&start)).unwrap();
    let enter = skipped.on_bridge_steps[0].0;
    assert!(enter > 100, "the vehicle starts on its approach");
    assert!(skipped.deflection_m[..enter].iter().all(|w| *w == 0.0));
    for (name, a, b) in [
        (
            "deflection",
            &skipped.deflection_m,
            &integrated.deflection_m,
        ),
        ("accel", &skipped.accel_mps2, &integrated.accel_mps2),
        ("moment", &skipped.moment_nm, &integrated.moment_nm),
    ] {
        let d = max_rel_diff(a, b);
        assert!(
            d < 1e-12,
            "{name}: skipping the bridge at rest changes it by {d:e}"
        );
    }
    let vd = |r: &CrossingResult| {
        r.vehicle_dofs
            .iter()
            .flatten()
            .copied()
            .collect::<Vec<f64>>()
    };
    assert!(max_rel_diff(&vd(&skipped), &vd(&integrated)) < 1e-12);
    // The vehicle really moves on the rough approach (else the comparison proves little).
    assert!(skipped.vehicle_dofs[enter / 2]
        .iter()
        .any(|x| x.abs() > 1e-5));
}

#[test]
fn stock_frequencies_match_table_5_11_and_eq_8_5() {
    let mut worst_table: f64 = 0.0;
    let (mut worst_eq, mut worst_higher): (f64, f64) = (0.0, 0.0);
    for b in stock::STOCK.iter() {
        let beam = Beam::new(&b.beam_spec()).unwrap();
        let f = beam.frequencies_hz();
        let eq85 = daf::vbi::beam::fn_simply_supported(b.span_m, b.ei_nm2, b.mass_per_m_kg);
        let rel_eq = (f[0] - eq85).abs() / eq85;
        let rel_table = (f[0] - b.fn_hz).abs() / b.fn_hz;
        worst_table = worst_table.max(rel_table);
        worst_eq = worst_eq.max(rel_eq);
        // 20 Hermite elements: mode 1 to 4.2e-7 at worst (measured), modes 2–4 to 1.1e-4.
        assert!(
            rel_eq < 1e-6,
            "{} m: FE f1 {:.4} vs Eq. 8.5 {:.4}",
            b.span_m,
            f[0],
            eq85
        );
        // Table 5.11 prints fn to 2–3 decimals; worst 0.35 % (measured).
        assert!(
            rel_table < 0.005,
            "{} m: FE f1 {:.4} vs Table 5.11 {}",
            b.span_m,
            f[0],
            b.fn_hz
        );
        for n in 2..=4 {
            let exact = (n as f64 * PI / b.span_m).powi(2) * (b.ei_nm2 / b.mass_per_m_kg).sqrt()
                / (2.0 * PI);
            let rel = (f[n - 1] - exact).abs() / exact;
            worst_higher = worst_higher.max(rel);
            assert!(
                rel < 3e-4,
                "{} m mode {n}: {} vs {exact}",
                b.span_m,
                f[n - 1]
            );
        }
    }
    eprintln!(
        "stock: worst FE f1 vs Table 5.11: {:.3} %; vs Eq. 8.5: {worst_eq:.3e}; modes 2-4 vs exact: {worst_higher:.3e}",
        worst_table * 100.0
    );
}

/// Section 6.4.1: SA6 mean vehicle on the 28 m stock bridge, 80 km/h, smooth road, with
/// axle-group spacings d1/d2 (centre to centre) of 4/9.4 (A), 4/7.1 (B), 5.7/7.1 m (C).
fn sa6_case(d1: f64, d2: f64) -> (f64, f64) {
    let p = daf::vbi::scenario::run_crossing(&daf::vbi::samples::sa6_section_6_4_1(d1, d2))
        .unwrap()
        .peak;
    (p.daf, p.accel_mps2)
}

#[test]
fn sa6_axle_group_spacing_experiment_section_6_4_1() {
    let a = sa6_case(4.0, 9.4);
    let b = sa6_case(4.0, 7.1);
    let c = sa6_case(5.7, 7.1);
    eprintln!(
        "Section 6.4.1 (ours vs thesis): A DAF {:.4} (1.01) a {:.4} (0.01); B {:.4} (1.046) a {:.4} (0.048); C {:.4} (1.057) a {:.4} (0.058)",
        a.0, a.1, b.0, b.1, c.0, c.1
    );
    assert!(
        a.0 < b.0 && b.0 < c.0,
        "expected DAF A < B < C, got {a:?} {b:?} {c:?}"
    );
    // Against the thesis's printed figures: half their last printed digit (1.01 and 0.01 are
    // printed to 2 decimals, the rest to 3) plus what our solver and the thesis's differ by
    // (measured: DAF +0.001 to +0.002, acceleration +0.001 in every case; ours 1.011/0.011,
    // 1.048/0.049, 1.058/0.059), so a change of 0.003 in DAF or 0.002 m/s² fails.
    for (ours, daf, acc, half_digit) in [
        (a, 1.01, 0.01, 0.005),
        (b, 1.046, 0.048, 0.0005),
        (c, 1.057, 0.058, 0.0005),
    ] {
        assert!(
            (ours.0 - daf).abs() < half_digit + 0.0025,
            "DAF {} vs thesis {daf}",
            ours.0
        );
        assert!(
            (ours.1 - acc).abs() < half_digit + 0.0015,
            "accel {} vs thesis {acc}",
            ours.1
        );
    }
}

#[test]
fn several_vehicles_superpose_for_moving_forces_and_probes_read_the_beam() {
    // Moving forces add no dynamics of their own, so the bridge is linear in them: two
    // forces at different speeds and accelerations on the bridge at once must give the sum
    // of the single-force responses (1e-9), in every output.
    let beam = Beam::new(&stock::by_span(30.0).unwrap().beam_spec()).unwrap();
    let mk = |p: f64, x0: f64, v: f64, a: f64| VehicleOnRoad {
        vehicle: Vehicle::new(&VehicleSpec::moving_force(p)).unwrap(),
        x_front_0_m: x0,
        speed_mps: v,
        accel_mps2: a,
    };
    let a = mk(200e3, 0.0, 22.0, 0.0);
    let b = mk(150e3, -15.0, 27.0, 0.8);
    let opts = SolverOptions {
        probes_m: vec![15.0, 7.5],
        ..SolverOptions::default()
    };
    let both = simulate(
        &beam,
        &[a.clone(), b.clone()],
        &RoadProfile::smooth(),
        &opts,
        None,
    )
    .unwrap();
    let n = both.len();
    // Each single run is made at least as long as the joint one, then compared sample by
    // sample over the joint horizon.
    let single = |v: &VehicleOnRoad| {
        let o = SolverOptions {
            tail_s: opts.tail_s + (both.len() as f64 - 1.0) * opts.dt_s,
            ..opts.clone()
        };
        simulate(
            &beam,
            std::slice::from_ref(v),
            &RoadProfile::smooth(),
            &o,
            None,
        )
        .unwrap()
    };
    let (sa, sb) = (single(&a), single(&b));
    for (name, x, y, z) in [
        (
            "deflection",
            &both.deflection_m,
            &sa.deflection_m,
            &sb.deflection_m,
        ),
        ("moment", &both.moment_nm, &sa.moment_nm, &sb.moment_nm),
        (
            "static moment",
            &both.static_moment_nm,
            &sa.static_moment_nm,
            &sb.static_moment_nm,
        ),
    ] {
        let sum: Vec<f64> = (0..n).map(|i| y[i] + z[i]).collect();
        let d = max_rel_diff(&sum, &x[..n]);
        assert!(d < 1e-9, "{name}: superposition off by {d:e}");
    }
    // The probe at midspan reads the midspan deflection.
    for i in 0..n {
        assert!(
            (both.probes_m[i][0] - both.deflection_m[i]).abs()
                <= 1e-12 * both.deflection_m[i].abs().max(1e-12)
        );
    }
}

/// The two-axle truck of Table 4.1 in an independent model: Lagrange equations of a rigid
/// body (bounce y_b, pitch θ, nose up positive) on two axles (bounce y_1, y_2), written about
/// static equilibrium, on a simply supported beam in `n_modes` sine modes with Rayleigh modal
/// damping (α, β), integrated by RK4 at `h`. The road is `A·sin(2πx/λ)` (`sine` = (A, λ);
/// A = 0: smooth); the truck starts at rest in static equilibrium on it, axle 1 at x = −0.5 m.
/// The tyre force is `W_i + k_t·δ_i + c_t·δ̇_i` with `δ_i = w(x_i) + r(x_i) − y_i` and
/// `δ̇_i = ẇ(x_i) + convective·v·w′(x_i) + v·r′(x_i) − ẏ_i` (`convective` switches the
/// moving-contact term); the midspan elastic moment by the mode-acceleration method,
/// `M = M_IL(P) + Σ_j μ(L/jπ)²·sin(jπ/2)·(q̈_j + (α + βω_j²)·q̇_j)`, which converges like
/// 1/j⁴ where the plain modal sum of EI·w″ converges like 1/j². Returns (peak moment, static
/// moment of the static loads at that instant) over the steps any axle is on the beam.
#[allow(clippy::too_many_arguments)]
fn two_axle_modal(
    l: f64,
    ei: f64,
    mu: f64,
    rayleigh: (f64, f64),
    spec: &VehicleSpec,
    sine: (f64, f64),
    convective: bool,
    v: f64,
    n_modes: usize,
    h: f64,
) -> (f64, f64) {
    let g = G_MPS2;
    let d = spec.axle_spacings_m[0];
    let ax = &spec.axles;
    let w = [spec.axle_loads_kg[0] * g, spec.axle_loads_kg[1] * g];
    // Sprung loads and the body they fix: mass, CG (rearward of axle 1), pitch inertia of a
    // uniform bar over the axles plus the preset's overhang at each end (docs/vbi.md).
    let f1 = w[0] - ax[0].mass_kg * g;
    let f2 = w[1] - ax[1].mass_kg * g;
    let mb = (f1 + f2) / g;
    let s_cg = f2 * d / (f1 + f2);
    let len = d + 2.0 * spec.body_overhang_m;
    let ib = mb * len * len / 12.0;
    let lever = [s_cg, s_cg - d]; // body point over axle i rises by y_b + lever_i·θ
    let ks = [ax[0].suspension_k_n_per_m, ax[1].suspension_k_n_per_m];
    let cs = [ax[0].suspension_c_ns_per_m, ax[1].suspension_c_ns_per_m];
    let kt = [ax[0].tyre_k_n_per_m, ax[1].tyre_k_n_per_m];
    let ct = [ax[0].tyre_c_ns_per_m, ax[1].tyre_c_ns_per_m];
    let ma = [ax[0].mass_kg, ax[1].mass_kg];
    let road = |x: f64| -> (f64, f64) {
        let k = 2.0 * PI / sine.1;
        (sine.0 * (k * x).sin(), sine.0 * k * (k * x).cos())
    };
    let om: Vec<f64> = (1..=n_modes)
        .map(|j| (j as f64 * PI / l).powi(2) * (ei / mu).sqrt())
        .collect();
    let x0 = -0.5;
    let pos = |t: f64, i: usize| x0 + v * t - if i == 0 { 0.0 } else { d };
    let nm = n_modes;
    // State: q (nm), q̇ (nm), then y_b, θ, y_1, y_2 and their rates.
    let deriv = |t: f64, s: &[f64]| -> (Vec<f64>, [f64; 2]) {
        let (q, qd) = (&s[..nm], &s[nm..2 * nm]);
        let z = &s[2 * nm..2 * nm + 4];
        let zd = &s[2 * nm + 4..2 * nm + 8];
        let mut p = [0.0; 2];
        let mut dq = vec![0.0; nm];
        for i in 0..2 {
            let x = pos(t, i);
            let on = x > 0.0 && x < l;
            let (mut wb, mut wbd) = (0.0, 0.0);
            if on {
                for j in 0..nm {
                    let k = (j + 1) as f64 * PI / l;
                    wb += q[j] * (k * x).sin();
                    wbd += qd[j] * (k * x).sin();
                    if convective {
                        wbd += v * q[j] * k * (k * x).cos();
                    }
                }
            }
            let (r, dr) = road(x);
            let delta = wb + r - z[2 + i];
            let ddot = wbd + v * dr - zd[2 + i];
            p[i] = kt[i] * delta + ct[i] * ddot; // dynamic tyre force, up on the axle
            if on {
                for j in 0..nm {
                    let k = (j + 1) as f64 * PI / l;
                    dq[j] += -2.0 / (mu * l) * (w[i] + p[i]) * (k * x).sin();
                }
            }
        }
        let mut out = vec![0.0; 2 * nm + 8];
        for j in 0..nm {
            out[j] = qd[j];
            out[nm + j] =
                dq[j] - (rayleigh.0 + rayleigh.1 * om[j] * om[j]) * qd[j] - om[j] * om[j] * q[j];
        }
        // Suspension forces (extension positive) act down on the body, up on the axle.
        let mut fs = [0.0; 2];
        for i in 0..2 {
            let e = z[0] + lever[i] * z[1] - z[2 + i];
            let ed = zd[0] + lever[i] * zd[1] - zd[2 + i];
            fs[i] = ks[i] * e + cs[i] * ed;
        }
        out[2 * nm..2 * nm + 4].copy_from_slice(zd);
        out[2 * nm + 4] = -(fs[0] + fs[1]) / mb;
        out[2 * nm + 5] = -(lever[0] * fs[0] + lever[1] * fs[1]) / ib;
        out[2 * nm + 6] = (fs[0] + p[0]) / ma[0];
        out[2 * nm + 7] = (fs[1] + p[1]) / ma[1];
        (out, [w[0] + p[0], w[1] + p[1]])
    };
    // Static equilibrium on the road at t = 0: Σ f_s = 0, Σ lever·f_s = 0,
    // f_s,i + k_t,i·(r_i − y_i) = 0, solved for (y_b, θ, y_1, y_2).
    let r0 = [road(pos(0.0, 0)).0, road(pos(0.0, 1)).0];
    let mut a = nalgebra::Matrix4::<f64>::zeros();
    let mut b = nalgebra::Vector4::<f64>::zeros();
    for i in 0..2 {
        // f_s,i = k_s,i·(y_b + lever_i·θ − y_i)
        let row = [ks[i], ks[i] * lever[i], 0.0, 0.0];
        for c in 0..4 {
            a[(0, c)] += row[c];
            a[(1, c)] += lever[i] * row[c];
            a[(2 + i, c)] += row[c];
        }
        a[(0, 2 + i)] -= ks[i];
        a[(1, 2 + i)] -= lever[i] * ks[i];
        a[(2 + i, 2 + i)] -= ks[i] + kt[i];
        b[2 + i] = -kt[i] * r0[i];
    }
    let z0 = a.lu().solve(&b).expect("static equilibrium");
    let il = |x: f64| if x <= l / 2.0 { x / 2.0 } else { (l - x) / 2.0 };
    let t_end = (l + d - x0) / v;
    let steps = (t_end / h).ceil() as usize;
    let mut s = vec![0.0; 2 * nm + 8];
    s[2 * nm..2 * nm + 4].copy_from_slice(z0.as_slice());
    let (mut best, mut best_static) = (f64::NEG_INFINITY, 0.0);
    for step in 0..=steps {
        let t = step as f64 * h;
        let (ds, forces) = deriv(t, &s);
        let (mut m, mut m_static, mut any) = (0.0, 0.0, false);
        for i in 0..2 {
            let x = pos(t, i);
            if x > 0.0 && x < l {
                any = true;
                m += forces[i] * il(x);
                m_static += w[i] * il(x);
            }
        }
        if any {
            for j in 0..nm {
                let jf = (j + 1) as f64;
                m += mu
                    * (l / (jf * PI)).powi(2)
                    * (jf * PI / 2.0).sin()
                    * (ds[nm + j] + (rayleigh.0 + rayleigh.1 * om[j] * om[j]) * s[nm + j]);
            }
            if m > best {
                best = m;
                best_static = m_static;
            }
        }
        let k1 = ds;
        let st =
            |k: &[f64], f: f64| -> Vec<f64> { s.iter().zip(k).map(|(a, b)| a + f * b).collect() };
        let k2 = deriv(t + 0.5 * h, &st(&k1, 0.5 * h)).0;
        let k3 = deriv(t + 0.5 * h, &st(&k2, 0.5 * h)).0;
        let k4 = deriv(t + h, &st(&k3, h)).0;
        for q in 0..s.len() {
            s[q] += h / 6.0 * (k1[q] + 2.0 * k2[q] + 2.0 * k3[q] + k4[q]);
        }
    }
    (best, best_static)
}

#[test]
fn two_axle_truck_matches_an_independent_modal_solution() {
    // Table 4.1's heavy two-axle truck on the 25 m and 40 m stock bridges at 60 and 100 km/h,
    // 3 % Rayleigh damping: the coupled FE solver against the independent model above
    // (different method: modal superposition, RK4, the vehicle from its own Lagrange
    // equations). Smooth road, tyre damping 0 (the presets); and a 3 mm sine road of 4 m
    // wavelength (axle hop near 100 km/h) with tyre damping 0 and 150 kN·s/m, the latter
    // large enough that the moving-contact term v·N′ of the tyre rate shows.
    let mut worst: f64 = 0.0;
    for span in [25.0, 40.0] {
        let b = stock::by_span(span).unwrap();
        let beam = Beam::new(&b.beam_spec()).unwrap();
        for kmh in [60.0, 100.0] {
            for (sine, c_t) in [
                ((0.0, 4.0), 0.0),
                ((0.003, 4.0), 0.0),
                ((0.003, 4.0), 150e3),
            ] {
                let mut spec = VehicleSpec::mean(VehicleClass::TwoAxle);
                for a in spec.axles.iter_mut() {
                    a.tyre_c_ns_per_m = c_t;
                }
                let v = kmh / 3.6;
                let opts = SolverOptions {
                    dt_s: 2.5e-4,
                    tail_s: 0.0,
                    ..SolverOptions::default()
                };
                let road = if sine.0 == 0.0 {
                    RoadProfile::smooth()
                } else {
                    RoadProfile::generate(
                        &RoadSpec::Sine {
                            amplitude_m: sine.0,
                            wavelength_m: sine.1,
                        },
                        -10.0,
                        span + 10.0,
                        0,
                    )
                    .unwrap()
                };
                let veh = on_road(&spec, v, 0.5);
                let fe = simulate(&beam, &[veh], &road, &opts, None)
                    .unwrap()
                    .peak()
                    .unwrap();
                let model = |convective: bool| {
                    two_axle_modal(
                        span,
                        b.ei_nm2,
                        b.mass_per_m_kg,
                        beam.rayleigh,
                        &spec,
                        sine,
                        convective,
                        v,
                        12,
                        2e-5,
                    )
                };
                let (m, ms) = model(true);
                let rel = (fe.total_moment_nm - m).abs() / m;
                let ddaf = fe.daf - m / ms;
                eprintln!(
                    "two-axle, {span} m, {kmh} km/h, road {sine:?}, c_t {c_t}: FE peak {:.2} kN·m DAF {:.5}; modal {:.2} kN·m DAF {:.5}: {:.4} %, ΔDAF {ddaf:+.5}",
                    fe.total_moment_nm / 1e3,
                    fe.daf,
                    m / 1e3,
                    m / ms,
                    rel * 100.0
                );
                worst = worst.max(rel);
                assert!(
                    rel < 1e-3,
                    "{span} m {kmh} km/h {sine:?} c_t {c_t}: {:.4} %",
                    rel * 100.0
                );
                assert!(
                    ddaf.abs() < 1e-3,
                    "{span} m {kmh} km/h c_t {c_t}: ΔDAF {ddaf}"
                );
                if c_t > 0.0 {
                    let (m0, _) = model(false);
                    eprintln!(
                        "  without v·w′ in the tyre rate: {:.2} kN·m ({:+.4} %)",
                        m0 / 1e3,
                        (m0 - m) / m * 100.0
                    );
                }
            }
        }
    }
    eprintln!(
        "two-axle vs modal: worst peak-moment difference {:.4} %",
        worst * 100.0
    );
}
