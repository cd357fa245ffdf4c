//! `aeroloop design SCENARIO --json` shows the numbers the controller cores hold: each checked
//! against the core built from the same scenario and read through its own API, and against an
//! independent computation where one exists (PI gains 2ζω and ω², the zero-order holds by the
//! matrix exponential, stable poles, the L1 condition the README quotes).
mod common;

use aeroloop::scenario::{load, ControllerConfig};
use aeroloop_components::adaptive::StateBaselineConfig;
use aeroloop_components::{InnerLoopNode, L1Node, StateLoopNode};
use aeroloop_schemas::NodeRole;
use common::{aeroloop, root, scratch, text, write};
use nalgebra::DMatrix;

fn design_json(file: &str) -> serde_json::Value {
    let out = aeroloop()
        .args(["design"])
        .arg(root().join("deploy").join(file))
        .arg("--json")
        .output()
        .expect("runs");
    assert!(out.status.success(), "{}", text(&out));
    serde_json::from_slice(&out.stdout).expect("json")
}

fn item<'a>(d: &'a serde_json::Value, name: &str) -> &'a serde_json::Value {
    d["items"]
        .as_array()
        .expect("items")
        .iter()
        .find(|i| i["name"] == name)
        .map(|i| &i["value"])
        .unwrap_or_else(|| panic!("{name} in {d}"))
}

fn matrix(v: &serde_json::Value) -> DMatrix<f64> {
    let rows: Vec<Vec<f64>> = v
        .as_array()
        .expect("rows")
        .iter()
        .map(|r| {
            r.as_array()
                .expect("row")
                .iter()
                .map(|x| x.as_f64().expect("number"))
                .collect()
        })
        .collect();
    let (n, m) = (rows.len(), rows.first().map_or(0, Vec::len));
    DMatrix::from_fn(n, m, |i, j| rows[i][j])
}

fn numbers(v: &serde_json::Value) -> Vec<f64> {
    v.as_array()
        .expect("array")
        .iter()
        .map(|x| x.as_f64().expect("number"))
        .collect()
}

/// The zero-order hold of (A, B) at `t`, by the exponential of [[A, B], [0, 0]] t.
fn zoh(a: &DMatrix<f64>, b: &DMatrix<f64>, t: f64) -> (DMatrix<f64>, DMatrix<f64>) {
    let (n, m) = b.shape();
    let mut big = DMatrix::zeros(n + m, n + m);
    big.view_mut((0, 0), (n, n)).copy_from(&(a * t));
    big.view_mut((0, n), (n, m)).copy_from(&(b * t));
    let e = big.exp();
    (
        e.view((0, 0), (n, n)).into_owned(),
        e.view((0, n), (n, m)).into_owned(),
    )
}

#[test]
fn the_inner_loops_design_is_the_cores_with_gains_2_zeta_omega_and_the_holds_of_its_axes() {
    let d = design_json("f16-ocm-stab-jam.toml");
    let loaded = load(&root().join("deploy/f16-ocm-stab-jam.toml")).expect("loads");
    let ControllerConfig::InnerLoop(c) = &loaded.value.controller else {
        panic!("an inner loop");
    };
    let node = InnerLoopNode::new(c).expect("builds");
    let core = node.core();
    assert_eq!(numbers(item(&d, "baseline.k_p")), core.baseline().k_p());
    assert_eq!(numbers(item(&d, "baseline.k_i")), core.baseline().k_i());
    let law = core.law().expect("augmented");
    assert_eq!(matrix(item(&d, "law.p")), *law.p());
    assert_eq!(matrix(item(&d, "law.gamma")), law.gamma());
    // Independently: the scenario's axes (ω, ζ) = (2, 1.5, 1) × 1/√2 give k_p = 2ζω, k_i = ω².
    let period = loaded.value.period_s(NodeRole::Controller);
    for (i, (w, zeta)) in [
        (2.0f64, 0.5f64.sqrt()),
        (1.5, 0.5f64.sqrt()),
        (1.0, 0.5f64.sqrt()),
    ]
    .into_iter()
    .enumerate()
    {
        assert!((core.baseline().k_p()[i] - 2.0 * zeta * w).abs() < 1e-12);
        assert!((core.baseline().k_i()[i] - w * w).abs() < 1e-12);
        let a = DMatrix::from_row_slice(2, 2, &[0.0, 1.0, -w * w, -2.0 * zeta * w]);
        let b = DMatrix::from_row_slice(2, 1, &[0.0, 1.0]);
        let (ad, bd) = zoh(&a, &b, period);
        let shown_ad = matrix(item(&d, &format!("reference.axis{i}.a_d")));
        let shown_bd = numbers(item(&d, &format!("reference.axis{i}.b_d")));
        assert!((shown_ad - ad).abs().max() < 1e-12, "axis {i} A_d");
        assert!((shown_bd[0] - bd[0]).abs() < 1e-12 && (shown_bd[1] - bd[1]).abs() < 1e-12);
        // Poles −ζω ± jω√(1−ζ²).
        let poles = item(&d, &format!("reference.axis{i}.poles"));
        let re = poles[0][0].as_f64().expect("re");
        let im = poles[1][1].as_f64().expect("im");
        assert!((re + zeta * w).abs() < 1e-9 && (im - w * (1.0 - zeta * zeta).sqrt()).abs() < 1e-9);
    }
    let rho = &item(&d, "law.euler_spectral_radius");
    assert_eq!(rho["stable"], true, "{rho}");
    // The F-16's trim: 528.1 ft/s at 15,000 ft, as the scenario asks, with a small residual.
    let trim = item(&d, "plant.trim.state");
    assert!((trim["vt_ft_s"].as_f64().expect("vt") - 528.1).abs() < 1e-6);
    assert!((trim["altitude_ft"].as_f64().expect("h") - 15000.0).abs() < 1e-6);
    assert!(item(&d, "plant.trim.residual").as_f64().expect("residual") < 1e-6);
    assert_eq!(matrix(item(&d, "plant.linearised.a")).shape(), (13, 13));
}

#[test]
fn the_state_loops_lqr_design_is_the_cores_with_a_stable_reference_and_its_exact_sampled_loop() {
    let d = design_json("linear-lqr-ocm.toml");
    let loaded = load(&root().join("deploy/linear-lqr-ocm.toml")).expect("loads");
    let ControllerConfig::StateLoop(c) = &loaded.value.controller else {
        panic!("a state loop");
    };
    let period = loaded.value.period_s(NodeRole::Controller);
    let node = StateLoopNode::new(c, period).expect("builds");
    let core = node.core();
    let (kind, k) = core.baseline_gain();
    assert_eq!(item(&d, "baseline.kind"), kind);
    assert_eq!(kind, "lqr_integral");
    assert_eq!(matrix(item(&d, "baseline.k")), *k);
    let (a_m, b_m) = core.reference().continuous();
    assert_eq!(matrix(item(&d, "reference.a_m")), *a_m);
    assert_eq!(
        matrix(item(&d, "law.p")),
        *core.law().expect("augmented").p()
    );
    // Independently: the LQR closed loop is stable, and the map shown is the exact sampled
    // nominal loop — the plant's hold under u = −K [x; ξ], ξ by forward Euler:
    // Φ = [[A_d − B_d K_x, −B_d K_ξ], [−T C, I]], Γ = [0; T I].
    for p in item(&d, "reference.poles").as_array().expect("poles") {
        assert!(p[0].as_f64().expect("re") < 0.0, "{p}");
    }
    let _ = b_m;
    let StateBaselineConfig::LqrIntegral(lqr) = &c.loop_config().baseline else {
        panic!("an LQR baseline");
    };
    let rows = |r: &Vec<Vec<f64>>| DMatrix::from_fn(r.len(), r[0].len(), |i, j| r[i][j]);
    let (a, b, c_out) = (rows(&lqr.a), rows(&lqr.b), rows(&lqr.c));
    let (n, m, p) = (a.nrows(), b.ncols(), c_out.nrows());
    let (pa, pb) = zoh(&a, &b, period);
    let k_x = k.view((0, 0), (m, n)).into_owned();
    let k_xi = k.view((0, n), (m, p)).into_owned();
    let mut phi = DMatrix::zeros(n + p, n + p);
    phi.view_mut((0, 0), (n, n)).copy_from(&(&pa - &pb * &k_x));
    phi.view_mut((0, n), (n, p)).copy_from(&(-(&pb * &k_xi)));
    phi.view_mut((n, 0), (p, n)).copy_from(&(&c_out * -period));
    phi.view_mut((n, n), (p, p)).fill_with_identity();
    let mut gamma = DMatrix::zeros(n + p, p);
    gamma.view_mut((n, 0), (p, p)).fill_with_identity();
    gamma *= period;
    assert_eq!(item(&d, "law.euler_spectral_radius")["stable"], true);
    assert!((matrix(item(&d, "reference.a_d")) - phi).abs().max() < 1e-10);
    assert!((matrix(item(&d, "reference.b_d")) - gamma).abs().max() < 1e-10);
    assert_eq!(a_m.nrows(), n + p);
}

#[test]
fn the_l1_design_shows_the_cores_condition_below_one() {
    let d = design_json("linear-l1.toml");
    let loaded = load(&root().join("deploy/linear-l1.toml")).expect("loads");
    let ControllerConfig::L1(c) = &loaded.value.controller else {
        panic!("an L1 controller");
    };
    let node = L1Node::new(c, loaded.value.period_s(NodeRole::Controller)).expect("builds");
    let design = node.core().design();
    assert_eq!(matrix(item(&d, "l1.a_m")), design.a_m);
    assert_eq!(matrix(item(&d, "l1.p")), design.p);
    let l = c.l1.lipschitz.expect("the scenario gives L_g");
    let cond = design
        .l1_condition(l, aeroloop_components::adaptive::l1::CHECK_TOLERANCE)
        .expect("evaluates");
    let shown = item(&d, "l1.condition");
    assert_eq!(shown["product"].as_f64(), Some(cond.product));
    assert_eq!(shown["holds"], true);
    // The value the README quotes for this scenario: ‖G‖_L1·(L_g + L_x) = 0.85.
    assert!((cond.product - 0.85).abs() < 0.01, "{}", cond.product);
    // Independently: P solves the Lyapunov equation with a symmetric positive-definite −(A_mᵀP + PA_m).
    let q = -(design.a_m.transpose() * &design.p + &design.p * &design.a_m);
    assert!((&q - q.transpose()).abs().max() < 1e-9);
    assert!(q.symmetric_eigenvalues().iter().all(|e| *e > 0.0));
}

#[test]
fn design_refuses_a_scenario_that_does_not_load_by_its_key() {
    let dir = scratch("design-bad");
    let broken = std::fs::read_to_string(root().join("deploy/linear-l1.toml"))
        .expect("deploy")
        .replacen("[controller]", "[controller]\nno_such_key = 1", 1);
    assert!(broken.contains("no_such_key"));
    let bad = write(&dir, "bad.toml", &broken);
    let out = aeroloop().arg("design").arg(&bad).output().expect("runs");
    assert_eq!(out.status.code(), Some(2), "{}", text(&out));
    assert!(
        String::from_utf8_lossy(&out.stderr).contains("no_such_key"),
        "{}",
        text(&out)
    );
    let out = aeroloop()
        .args(["design", "no-such-scenario.toml"])
        .output()
        .expect("runs");
    assert_eq!(out.status.code(), Some(2), "{}", text(&out));
}

#[test]
fn the_scalar_controllers_gains_are_study_001s_closed_forms_and_miac_shows_its_cores_design() {
    let d = design_json("scalar-ocm.toml");
    // deploy/scalar-ocm.toml: a = −1, b = 1, a_m = −5, b_m = 1, ε = 0.1, λ = −1, Γ = 1000,
    // ν = 0.5, the slow-actuator command with the law on b. With ελ = −0.1:
    // k_x = (a/b)(a_m/(ελ) − 1) = −49, k_r = a b_m/(b ελ) = 10, p = −1/(2 a_m) = 0.1,
    // c_e = Γ p b = 100, c_θ = Γ ν p b²/a_m = −10.
    let (a, b, a_m, b_m, el, gamma, nu) =
        (-1.0f64, 1.0f64, -5.0f64, 1.0f64, -0.1f64, 1000.0f64, 0.5f64);
    let p = -1.0 / (2.0 * a_m);
    let close = |name: &str, want: f64| {
        let got = item(&d, name).as_f64().unwrap_or_else(|| panic!("{name}"));
        assert!(
            (got - want).abs() < 1e-9 * want.abs().max(1.0),
            "{name}: {got} vs {want}"
        );
    };
    close("baseline.k_x", (a / b) * (a_m / el - 1.0));
    close("baseline.k_r", a * b_m / (b * el));
    close("epsilon", 0.1);
    let law = item(&d, "law.coefficients");
    assert!((law["c_e"].as_f64().expect("c_e") - gamma * p * b).abs() < 1e-9);
    assert!((law["c_theta"].as_f64().expect("c_θ") - gamma * nu * p * b * b / a_m).abs() < 1e-9);

    for file in ["linear-miac-gpc.toml", "linear-miac-rst.toml"] {
        let d = design_json(file);
        let loaded = load(&root().join("deploy").join(file)).expect("loads");
        let ControllerConfig::Miac(c) = &loaded.value.controller else {
            panic!("a MIAC controller");
        };
        let node =
            aeroloop_components::MiacNode::new(c, loaded.value.period_s(NodeRole::Controller))
                .expect("builds");
        assert_eq!(
            numbers(item(&d, "model.parameters")),
            node.design_parameters().collect::<Vec<f64>>()
        );
        match (node.gpc(), node.rst()) {
            (Some(g), None) => assert_eq!(numbers(item(&d, "gpc.gain")), g.gain()),
            (None, Some(r)) => {
                assert_eq!(numbers(item(&d, "rst.r")), r.design().r.coefficients());
                assert_eq!(numbers(item(&d, "rst.s")), r.design().s.coefficients());
                assert_eq!(numbers(item(&d, "rst.t")), r.design().t.coefficients());
            }
            other => panic!("{file}: {other:?}"),
        }
    }
}
