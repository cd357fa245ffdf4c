//! The anti-windup MRAC of study 003 (Karason & Annaswamy) against known answers: the slides'
//! first-order example with rate and magnitude limits (plain MRAC winds up, the anti-windup law
//! does not), the closed form of `e_u` with known `Λ` and fixed gains (which also shows the stated
//! forward-Euler discretisation converging at first order), the Lyapunov function without
//! saturation, the integrator reset's conditions, and the validation (including the closed-form
//! forward-Euler bound `γ · regressor_max² · T < 2`).
use aeroloop_components::adaptive::anti_windup::{
    AntiWindupConfig, AntiWindupDivergence, AntiWindupMrac, IntegralConfig, LambdaBounds,
};
use aeroloop_components::adaptive::{GainConfig, LinearReferenceConfig, WeightBoundConfig};

/// The slides' example: plant `ẋ = a_p x + b_p λ sat(u)`, `a_p = 0.6` (unstable), `b_p = 1`;
/// model `a_m = −1`, `b_m = 1`; `|u| ≤ 5`, `|u̇| ≤ 10` (optional).
const A_P: f64 = 0.6;
const U_MAX: f64 = 5.0;

fn scalar(anti_windup: bool, gamma: f64, rate: bool) -> AntiWindupConfig {
    AntiWindupConfig {
        reference: LinearReferenceConfig {
            a_m: vec![vec![-1.0]],
            b_m: vec![vec![1.0]],
            x_m0: None,
        },
        b: vec![vec![1.0]],
        lambda_sign: vec![1.0],
        lambda0: None,
        lambda_bounds: LambdaBounds {
            min: 0.25,
            max: 4.0,
        },
        q: vec![vec![1.0]],
        gamma: GainConfig::Scalar(gamma),
        gamma_lambda: GainConfig::Scalar(1.0),
        u_min: vec![-U_MAX],
        u_max: vec![U_MAX],
        rate_max: rate.then(|| vec![10.0]),
        anti_windup,
        k0: None,
        bound: WeightBoundConfig::NormClip { max_norm: 1e4 },
        divergence: AntiWindupDivergence {
            max_gain_norm: 9e3,
            max_command: 1e9,
        },
        regressor_max: 8.0,
        enable_at_s: 0.0,
        disable_at_s: None,
        integral: None,
    }
}

/// The exact zero-order-hold step of `ẋ = a x + λ u` over `dt`.
fn plant_step(x: f64, u: f64, lambda: f64, dt: f64) -> f64 {
    let ead = (A_P * dt).exp();
    ead * x + (ead - 1.0) / A_P * lambda * u
}

/// What a closed-loop run measured.
#[derive(Debug, Default)]
struct Run {
    max_gain: f64,
    max_x: f64,
    rms_e: f64,
    /// max |e| over the last `tail_s` seconds (reference at rest, saturation over).
    tail_max_e: f64,
    tail_saturated: bool,
}

/// Doublets ±`amp` (5 s each half) starting at 1, 11 and 21 s, then `r = 0` until 40 s.
fn doublets(t: f64, amp: f64) -> f64 {
    let s = t - 1.0;
    if !(0.0..30.0).contains(&s) {
        return 0.0;
    }
    if s % 10.0 < 5.0 {
        amp
    } else {
        -amp
    }
}

fn fly(config: &AntiWindupConfig, amp: f64, dt: f64) -> Run {
    let mut law = AntiWindupMrac::new(config, dt).expect("valid test config");
    let steps = (40.0 / dt).round() as usize;
    let tail_from = 35.0;
    let (mut x, mut run, mut se) = (0.0, Run::default(), 0.0);
    for k in 0..steps {
        let t = k as f64 * dt;
        let status = law.step(t, &[x], &[doublets(t, amp)]).expect("lengths");
        let e = law.error()[0];
        se += e * e;
        run.max_gain = run.max_gain.max(law.gains().amax());
        run.max_x = run.max_x.max(x.abs());
        if t >= tail_from {
            run.tail_max_e = run.tail_max_e.max(e.abs());
            run.tail_saturated |= status.saturated;
        }
        x = plant_step(x, law.command()[0], 1.0, dt);
    }
    run.rms_e = (se / steps as f64).sqrt();
    run
}

#[test]
fn plain_mrac_winds_up_where_anti_windup_stays_bounded() {
    let dt = 1e-3;
    let plain = fly(&scalar(false, 5.0, true), 3.0, dt);
    let aw = fly(&scalar(true, 5.0, true), 3.0, dt);
    println!("plain MRAC: {plain:?}\nanti-windup: {aw:?}");
    // The ideal gains: k_x* = (a_m − a_p)/b = −1.6, k_r* = b_m/b = 1.
    let ideal = 1.6f64;
    // Anti-windup: the gains stay near the ideal ones, the state inside the region from which
    // |u| ≤ 5 can bring it back (|x| < u_max / a_p = 8.33), and tracking returns once r rests.
    assert!(
        aw.max_gain < 1.5 * ideal,
        "anti-windup max |K| {}",
        aw.max_gain
    );
    assert!(aw.max_x < U_MAX / A_P, "anti-windup max |x| {}", aw.max_x);
    assert!(!aw.tail_saturated && aw.tail_max_e < 0.05, "{aw:?}");
    // Plain MRAC on the same loop: the gains wind up to the clip (10⁴) and the state leaves the
    // region of attraction — the unstable plant escapes.
    assert!(
        plain.max_gain > 1000.0 * ideal,
        "plain max |K| {}",
        plain.max_gain
    );
    assert!(plain.max_x > U_MAX / A_P, "plain max |x| {}", plain.max_x);
}

#[test]
fn magnitude_saturation_alone_also_winds_up_plain_mrac() {
    let dt = 1e-3;
    let plain = fly(&scalar(false, 5.0, false), 4.0, dt);
    let aw = fly(&scalar(true, 5.0, false), 4.0, dt);
    println!("plain MRAC: {plain:?}\nanti-windup: {aw:?}");
    assert!(aw.max_gain < 1.5 * 1.6 && aw.max_x < U_MAX / A_P);
    assert!(plain.max_gain > 20.0 * aw.max_gain, "{plain:?}");
    assert!(plain.tail_max_e > 10.0 * aw.tail_max_e, "{plain:?}");
}

/// With `λ̂ = λ` known and fixed ideal gains, `ė_u = A_m e_u` exactly in continuous time, so
/// `e_u(t) = e^{a_m t} e_u(0)` however hard the command saturates, while `e` itself is far from
/// it. The discrete core matches to O(T) (forward Euler for `e_Δ`, ZOH for the plant's input).
fn e_u_closed_form_error(dt: f64) -> (f64, f64) {
    let mut c = scalar(true, 1.0, false);
    c.k0 = Some(vec![vec![-1.6], vec![1.0]]);
    c.enable_at_s = 1e9; // gains and λ̂ fixed
    c.regressor_max = 1.0;
    let mut law = AntiWindupMrac::new(&c, dt).expect("valid");
    let (mut x, x0) = (0.5, 0.5);
    let (mut worst_u, mut worst_e) = (0.0f64, 0.0f64);
    let steps = (5.0 / dt).round() as usize;
    for k in 0..steps {
        let t = k as f64 * dt;
        // r = 8: u = −1.6 x + 8 starts at 7.2, far beyond the limit of 5.
        law.step(t, &[x], &[8.0]).expect("lengths");
        let closed = x0 * (-t).exp();
        worst_u = worst_u.max((law.error_u()[0] - closed).abs());
        worst_e = worst_e.max((law.error()[0] - closed).abs());
        x = plant_step(x, law.command()[0], 1.0, dt);
    }
    (worst_u, worst_e)
}

#[test]
fn e_delta_model_explains_the_saturation_exactly() {
    let (u1, e1) = e_u_closed_form_error(1e-3);
    let (u2, _) = e_u_closed_form_error(5e-4);
    println!("max |e_u − e^(−t) e0|: {u1:.3e} (T = 1 ms), {u2:.3e} (T = 0.5 ms); max |e − e^(−t) e0| = {e1:.3}");
    assert!(
        e1 > 0.2 && e1 > 50.0 * u1,
        "the saturation must matter: e departs from the closed form by {e1}"
    );
    assert!(u1 < 5e-3, "e_u follows e^(a_m t) e0 to {u1}");
    let order = u1 / u2;
    assert!(
        (1.7..2.3).contains(&order),
        "first-order convergence, ratio {order}"
    );
}

/// Without saturation `Δu = 0`, `e_Δ = 0`, and `V = p e² + |λ| k̃ᵀ k̃ / γ + λ̃²/γ_λ` decreases
/// along `V̇ = −q e²`; checked step by step and in total against `−∫ q e² dt`.
#[test]
fn lyapunov_function_decreases_without_saturation() {
    let (dt, gamma, lambda) = (1e-3, 5.0, 2.0);
    let mut c = scalar(true, gamma, false);
    c.u_min = vec![-1e6];
    c.u_max = vec![1e6];
    c.regressor_max = 3.0;
    let mut law = AntiWindupMrac::new(&c, dt).expect("valid");
    let p = law.p()[(0, 0)];
    assert!((p - 0.5).abs() < 1e-12, "p = q / (−2 a_m) = 1/2, got {p}");
    let ideal = [(-1.0 - A_P) / lambda, 1.0 / lambda];
    let v = |law: &AntiWindupMrac, e: f64| {
        let k = law.gains();
        let kt = [k[(0, 0)] - ideal[0], k[(1, 0)] - ideal[1]];
        let lt = law.lambda_hat()[0] - lambda;
        p * e * e + lambda * (kt[0] * kt[0] + kt[1] * kt[1]) / gamma + lt * lt
    };
    let mut x = 1.0;
    let (mut v_prev, mut v0, mut dissipated, mut worst_rise) = (f64::NAN, 0.0, 0.0, 0.0f64);
    let steps = 20_000;
    for k in 0..steps {
        let t = k as f64 * dt;
        let r = (t).sin() + 0.5 * (2.3 * t).sin();
        let status = law.step(t, &[x], &[r]).expect("lengths");
        assert!(!status.saturated);
        assert_eq!(law.e_delta()[0], 0.0);
        // V at t_k: the gains before this step's update.
        let e = law.error()[0];
        let vk = if k == 0 {
            v(&AntiWindupMrac::new(&c, dt).expect("valid"), e)
        } else {
            v_prev
        };
        if k == 0 {
            v0 = vk;
        }
        x = plant_step(x, law.command()[0], lambda, dt);
        dissipated += dt * e * e; // q = 1
                                  // V at t_{k+1}: e from the next state and the updated gains.
        let x_m_next = law.reference_state()[0] * (-dt).exp() + (1.0 - (-dt).exp()) * r;
        let v_next = v(&law, x - x_m_next);
        worst_rise = worst_rise.max(v_next - vk);
        v_prev = v_next;
    }
    let v_end = v_prev;
    println!("V(0) = {v0:.4}, V(20 s) = {v_end:.4}, ∫q e² = {dissipated:.4}, worst step rise {worst_rise:.2e}");
    // The λ̂ term stays (λ̂ cannot learn without saturation: Δu = 0), λ̃² = 1; the rest decays.
    assert!(
        v_end - 1.0 < 0.01 * (v0 - 1.0),
        "V must fall: {v0} → {v_end}"
    );
    // Each step rises at most by the O(T²) of the discretisation.
    assert!(worst_rise < 1e-5 * v0, "V rose by {worst_rise} in one step");
    // V(0) − V(T) = ∫ q e² dt to the discretisation error.
    let rel = ((v0 - v_end) - dissipated).abs() / dissipated;
    assert!(
        rel < 0.02,
        "V(0) − V(T) = {} vs ∫ q e² = {dissipated}",
        v0 - v_end
    );
}

/// The error-integral augmentation: `x = [x_p; x_c]`, `ẋ_c = x_p − r`, with the reference model
/// `(s + 4)²` and its integrator rows `[1 0]`, `−1`.
fn integral(reset: bool, k_r: f64) -> AntiWindupConfig {
    let mut c = scalar(true, 1.0, false);
    c.reference = LinearReferenceConfig {
        a_m: vec![vec![-8.0, -16.0], vec![1.0, 0.0]],
        b_m: vec![vec![0.0], vec![-1.0]],
        x_m0: None,
    };
    c.b = vec![vec![1.0], vec![0.0]];
    c.q = vec![vec![1.0, 0.0], vec![0.0, 1.0]];
    c.k0 = Some(vec![vec![0.0], vec![0.0], vec![k_r]]);
    c.enable_at_s = 1e9;
    c.regressor_max = 1.0;
    c.integral = Some(IntegralConfig {
        h: vec![vec![1.0]],
        limit: vec![0.5],
        reset,
        reset_u0: 4.0,
    });
    c
}

/// Drives the integrator with `x_p = 0`, `r = 1` for 1 s (`x_c = −t`, past its limit 0.5), then
/// `x_p = 2` (`ẋ_c` turns positive: an extremum). Returns (reset times, x_c after them, the largest
/// step of `e_u`'s integral entry, x_c at 1.5 s).
fn drive_integrator(config: &AntiWindupConfig) -> (Vec<f64>, Vec<f64>, f64, f64) {
    let dt = 1e-3;
    let mut law = AntiWindupMrac::new(config, dt).expect("valid");
    let (mut resets, mut after, mut worst_jump, mut prev, mut at_15) =
        (vec![], vec![], 0.0f64, None, 0.0);
    for k in 0..1500 {
        let t = k as f64 * dt;
        let x_p = if t < 1.0 - 1e-9 { 0.0 } else { 2.0 };
        let status = law.step(t, &[x_p], &[1.0]).expect("lengths");
        if status.reset {
            resets.push(t);
            after.push(law.state()[1]);
        }
        let eu: f64 = law.error_u()[1];
        if let Some(p) = prev {
            let step: f64 = eu - p;
            worst_jump = worst_jump.max(step.abs());
        }
        prev = Some(eu);
        at_15 = law.integral_state()[0];
    }
    (resets, after, worst_jump, at_15)
}

#[test]
fn integrator_reset_fires_at_the_extremum_while_the_command_is_large() {
    // |u| = 10 ≥ u0 = 4: reset at the step where ẋ_c changes sign (t = 1 s, x_c = −1), to the
    // limit.
    let (resets, after, jump, at_15) = drive_integrator(&integral(true, 10.0));
    println!("resets at {resets:?}, x_c after {after:?}, largest e_u step {jump:.2e}");
    assert_eq!(resets.len(), 1);
    assert!((resets[0] - 1.0).abs() < 1e-9, "reset at {}", resets[0]);
    assert_eq!(after[0], -0.5);
    // x_c(1.5 s) = −0.5 + 0.5 s · 1 (ẋ_c = +1 from the reset on).
    assert!(at_15.abs() < 1e-9, "x_c(1.5) = {at_15}");
    // e jumps by 0.5 at the reset; e_u does not (e_Δ absorbs it): only O(T) steps.
    assert!(jump < 0.01, "e_u jumped by {jump}");
    // Without the reset: x_c keeps its wound-up value, −1 + 0.5.
    let (none, _, _, at_15) = drive_integrator(&integral(false, 10.0));
    assert!(none.is_empty());
    assert!((at_15 - (-1.0 + 0.5)).abs() < 1e-9, "x_c(1.5) = {at_15}");
    // |u| = 0.1 < u0: condition (ii) fails, no reset.
    let (none, _, _, _) = drive_integrator(&integral(true, 0.1));
    assert!(none.is_empty());
}

fn keys(c: &AntiWindupConfig, dt: f64) -> Vec<String> {
    c.validate(dt).into_iter().map(|e| e.key).collect()
}

#[test]
fn bad_configs_are_refused_with_the_key() {
    let dt = 1e-3;
    assert!(keys(&scalar(true, 5.0, true), dt).is_empty());
    let mut c = scalar(true, 5.0, true);
    c.reference.a_m = vec![vec![0.5]];
    assert!(keys(&c, dt).contains(&"reference.a_m".to_string()));
    let mut c = scalar(true, 5.0, true);
    c.gamma = GainConfig::Scalar(0.0);
    assert_eq!(keys(&c, dt), ["gamma"]);
    let mut c = scalar(true, 5.0, true);
    c.gamma = GainConfig::Matrix(vec![vec![1.0, 2.0], vec![2.0, 1.0]]);
    assert_eq!(keys(&c, dt), ["gamma"]);
    let mut c = scalar(true, 5.0, true);
    c.gamma_lambda = GainConfig::Scalar(-1.0);
    assert_eq!(keys(&c, dt), ["gamma_lambda"]);
    let mut c = scalar(true, 5.0, true);
    c.u_max = vec![-6.0];
    assert_eq!(keys(&c, dt), ["u_max[0]"]);
    let mut c = scalar(true, 5.0, true);
    c.rate_max = Some(vec![0.0]);
    assert_eq!(keys(&c, dt), ["rate_max[0]"]);
    let mut c = scalar(true, 5.0, true);
    c.b = vec![vec![1.0], vec![0.0]];
    assert_eq!(keys(&c, dt), ["b"]);
    let mut c = scalar(true, 5.0, true);
    c.k0 = Some(vec![vec![1.0]]);
    assert_eq!(keys(&c, dt), ["k0"]);
    let mut c = scalar(true, 5.0, true);
    c.lambda_sign = vec![0.5];
    assert_eq!(keys(&c, dt), ["lambda_sign[0]"]);
    // The clip keeps ‖K‖ ≤ 1e4 (one column): a trip at 1e5 could never fire (the deploy
    // scenarios had it); just below the clip it can.
    let mut c = scalar(true, 5.0, true);
    c.divergence.max_gain_norm = 1e5;
    assert_eq!(keys(&c, dt), ["divergence.max_gain_norm"]);
    c.divergence.max_gain_norm = 1e4;
    assert_eq!(keys(&c, dt), ["divergence.max_gain_norm"]);
    c.divergence.max_gain_norm = 9999.0;
    assert!(keys(&c, dt).is_empty());
    // A non-scalar Γ with the projection: refused (it keeps the bound, not V̇ ≤ 0).
    let mut c = scalar(true, 5.0, true);
    c.bound = WeightBoundConfig::Projection {
        theta_max: 100.0,
        epsilon: 0.1,
    };
    c.divergence.max_gain_norm = 99.0;
    assert!(
        keys(&c, dt).is_empty(),
        "a scalar Γ with the projection stands"
    );
    c.gamma = GainConfig::Diagonal(vec![5.0, 2.0]);
    assert_eq!(keys(&c, dt), ["gamma"]);
    let mut c = integral(true, 1.0);
    assert!(keys(&c, dt).is_empty());
    c.reference.a_m[1][0] = 2.0;
    assert_eq!(keys(&c, dt), ["reference.a_m"]);
    // Forward Euler of ė_Δ = A_m e_Δ: a_m = −250 at T = 10 ms has 1 + T a_m = −1.5.
    let mut c = scalar(true, 1e-3, false);
    c.reference.a_m = vec![vec![-250.0]];
    c.reference.b_m = vec![vec![250.0]];
    assert!(keys(&c, 0.01).contains(&"reference.a_m".to_string()));
}

/// `a_m = −1`, `p = 1/2`, `b = λ = 1`: the frozen-regressor loop `s² + s + g/2 = 0` is
/// forward-Euler stable iff `g T < 2` (`|1 + T s|² = 1 − T + T² g/2` for the complex pair), with
/// `g = γ regressor_max²`. At T = 10 ms and regressor_max = 10 the bound is γ = 2.
#[test]
fn forward_euler_bound_on_gamma_is_the_closed_form() {
    let verdict = |gamma: f64| {
        let mut c = scalar(true, gamma, false);
        c.lambda_bounds = LambdaBounds { min: 0.5, max: 1.0 };
        c.regressor_max = 10.0;
        keys(&c, 0.01)
    };
    assert!(verdict(1.9).is_empty());
    assert!(verdict(1.99).is_empty());
    assert_eq!(verdict(2.01), ["gamma"]);
    assert_eq!(verdict(2.1), ["gamma"]);
}
