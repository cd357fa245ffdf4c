//! `aeroloop design SCENARIO [--json]`: what loading the scenario computed, shown.
//!
//! The numbers are read back from the cores the run would step — built by the same
//! constructors the wiring uses, then asked through their accessors — not recomputed from the
//! configuration: the baseline's gains (PI + dynamic inversion, LQR with integral action, a
//! fixed state feedback), the reference model as configured and as discretised for the
//! controller's period with its poles, the adaptive law's `Γ` and the `P` of its Lyapunov
//! equation, the L1 design and its L1-norm condition over its `ω` grid, and the F-16 plant's trim
//! with the linearisation at it.
use crate::scenario::{ControllerConfig, PlantConfig, Scenario};
use aeroloop_components::adaptive::l1::{CHECK_TOLERANCE, OMEGA_GRID};
use aeroloop_components::adaptive::{AdaptiveLaw, ErrorPropagation, EULER_CHECK_REGRESSOR_NORM};
use aeroloop_components::f16::{linearise, LinearisationConfig, CONTROL_NAMES, STATE_NAMES};
use aeroloop_components::{
    AntiWindupNode, ControllerNode, F16PlantNode, InnerLoopNode, L1Node, MiacNode, StateLoopNode,
};
use aeroloop_schemas::NodeRole;
use nalgebra::DMatrix;
use serde::Serialize;
use serde_json::{json, Value};

/// One number, vector or matrix of the design.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct Item {
    /// Its name (`k_p`, `reference.a_d`, `law.p`).
    pub name: String,
    /// What it is.
    pub what: String,
    /// A number, an array, or an array of rows.
    pub value: Value,
}

/// The design of one scenario.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct DesignReport {
    /// The scenario's `[run] name`.
    pub scenario: String,
    /// The controller's kind.
    pub controller: String,
    /// The controller's period, s.
    pub period_s: f64,
    /// What was computed, in order.
    pub items: Vec<Item>,
    /// What this command does not show yet for this scenario.
    pub not_shown: Vec<String>,
}

/// A matrix as rows.
#[must_use]
pub fn rows(m: &DMatrix<f64>) -> Value {
    Value::Array(
        (0..m.nrows())
            .map(|r| json!(m.row(r).iter().copied().collect::<Vec<f64>>()))
            .collect(),
    )
}

/// The eigenvalues of `m` as `[re, im]` pairs, sorted by real part.
fn poles(m: &DMatrix<f64>) -> Value {
    if !m.is_square() || m.nrows() == 0 {
        return json!([]);
    }
    let mut p: Vec<(f64, f64)> = m
        .clone()
        .complex_eigenvalues()
        .iter()
        .map(|c| (c.re, c.im))
        .collect();
    p.sort_by(|a, b| a.0.total_cmp(&b.0).then(a.1.total_cmp(&b.1)));
    json!(p.iter().map(|(re, im)| [*re, *im]).collect::<Vec<_>>())
}

struct Items(Vec<Item>);

impl Items {
    fn put(&mut self, name: &str, what: &str, value: Value) {
        self.0.push(Item {
            name: name.to_string(),
            what: what.to_string(),
            value,
        });
    }

    fn euler(&mut self, rho: f64, phi: f64) {
        self.put(
            "law.euler_spectral_radius",
            "the Γ·T check `check` makes: the spectral radius of the frozen-regressor loop's one-period map at ‖Φ‖ = regressor_norm (stable below 1)",
            json!({"radius": rho, "regressor_norm": phi, "stable": rho < 1.0}),
        );
    }

    fn law(&mut self, law: &AdaptiveLaw) {
        self.put("law.gamma", "Γ, the adaptation gain", rows(&law.gamma()));
        self.put(
            "law.p",
            "P, the solution of P A_m + A_mᵀ P = −Q the law is built on",
            rows(law.p()),
        );
        self.put(
            "law.ocm_term",
            "the optimal control modification's Wᵀ term (zero for other laws)",
            rows(law.ocm_term()),
        );
        self.put("law.basis_len", "basis functions Φ", json!(law.basis_len()));
    }
}

/// The design `s` would fly with.
pub fn design(s: &Scenario) -> anyhow::Result<DesignReport> {
    let period = s.period_s(NodeRole::Controller);
    let mut items = Items(Vec::new());
    let mut not_shown = Vec::new();
    let kind = match &s.controller {
        ControllerConfig::Scalar(_) => "scalar",
        ControllerConfig::InnerLoop(_) => "inner_loop",
        ControllerConfig::StateLoop(_) => "state_loop",
        ControllerConfig::L1(_) => "l1",
        ControllerConfig::AntiWindup(_) => "anti_windup",
        ControllerConfig::Miac(_) => "miac",
    };
    match &s.controller {
        ControllerConfig::InnerLoop(c) => {
            let node = InnerLoopNode::new(c)?;
            let core = node.core();
            let b = core.baseline();
            items.put(
                "baseline.k_p",
                "PI proportional gains, per axis",
                json!(b.k_p()),
            );
            items.put(
                "baseline.k_i",
                "PI integral gains, per axis",
                json!(b.k_i()),
            );
            let reference = core.reference();
            for i in 0..reference.axes() {
                let Some(axis) = reference.axis(i) else {
                    continue;
                };
                let (w2, tzw, gain, ad, bd) = (
                    axis.omega2,
                    axis.two_zeta_omega,
                    axis.gain,
                    axis.ad,
                    axis.bd,
                );
                let a = DMatrix::from_row_slice(2, 2, &[0.0, 1.0, -w2, -tzw]);
                items.put(
                    &format!("reference.axis{i}.a_m"),
                    "the axis's model ẋ = A_m x + B_m δ, [[0, 1], [−ω², −2ζω]]",
                    rows(&a),
                );
                items.put(
                    &format!("reference.axis{i}.gain"),
                    "B_m's gain",
                    json!(gain),
                );
                items.put(
                    &format!("reference.axis{i}.poles"),
                    "poles of A_m, [re, im]",
                    poles(&a),
                );
                items.put(
                    &format!("reference.axis{i}.a_d"),
                    "A_d, its zero-order hold at the controller period",
                    rows(&DMatrix::from_column_slice(2, 2, ad.as_slice())),
                );
                items.put(
                    &format!("reference.axis{i}.b_d"),
                    "B_d, its zero-order hold at the controller period",
                    json!(bd.as_slice()),
                );
            }
            match core.law() {
                Some(law) => items.law(law),
                None => not_shown.push("no adaptive augmentation".to_string()),
            }
            // The check `aeroloop check` makes of Γ·T (forward Euler on the PI rate loop's
            // error dynamics, with the core's own gains): below 1 is stable.
            if let Some(aug) = &c.inner_loop.augmentation {
                let phi = aug.law.regressor_norm.unwrap_or(EULER_CHECK_REGRESSOR_NORM);
                let dynamics = core.error_dynamics();
                if let Some(rho) =
                    aug.law
                        .euler_spectral_radius(dynamics, period, phi, ErrorPropagation::Euler)
                {
                    items.euler(rho, phi);
                }
            }
        }
        ControllerConfig::StateLoop(c) => {
            let node = StateLoopNode::new(c, period)?;
            let core = node.core();
            let (baseline, k) = core.baseline_gain();
            items.put("baseline.kind", "the baseline", json!(baseline));
            items.put("baseline.k", "the baseline's gain K (u = −K x …)", rows(k));
            let (a_m, b_m) = core.reference().continuous();
            let (a_d, b_d) = core.reference().discrete();
            items.put(
                "reference.a_m",
                "A_m (the LQR's nominal closed loop)",
                rows(a_m),
            );
            items.put("reference.b_m", "B_m", rows(b_m));
            items.put("reference.poles", "poles of A_m, [re, im]", poles(a_m));
            let sampled = if baseline == "lqr_integral" {
                "A_d, the sampled map the model steps with: the exact sampled nominal loop (u held, ξ by forward Euler)"
            } else {
                "A_d, the zero-order hold at the controller period"
            };
            items.put("reference.a_d", sampled, rows(a_d));
            items.put("reference.b_d", "B_d", rows(b_d));
            match core.law() {
                Some(law) => items.law(law),
                None => not_shown.push("no adaptive augmentation".to_string()),
            }
            if let Some((rho, phi)) = c.loop_config().euler_check(period) {
                items.euler(rho, phi);
            }
        }
        ControllerConfig::L1(c) => {
            let node = L1Node::new(c, period)?;
            let d = node.core().design();
            for (name, what, m) in [
                ("l1.a", "A, the plant's design model", &d.a),
                ("l1.b1", "B1, the matched input", &d.b1),
                ("l1.b2", "B2, the unmatched input", &d.b2),
                ("l1.k_x", "K_x, the state feedback", &d.k_x),
                ("l1.k_z", "K_z, the command feed-forward", &d.k_z),
                ("l1.a_m", "A_m = A − B1 K_x, the reference model", &d.a_m),
                ("l1.b_m", "B_m", &d.b_m),
                ("l1.p", "P, the solution of A_mᵀ P + P A_m = −Q", &d.p),
            ] {
                items.put(name, what, rows(m));
            }
            items.put("l1.a_m_poles", "poles of A_m, [re, im]", poles(&d.a_m));
            items.put("l1.k", "k, the filter's gains D(s) = 1/s", json!(d.k));
            items.put(
                "l1.omega_bounds",
                "[ω_l, ω_u], the input-gain range",
                json!([d.omega_bounds.0, d.omega_bounds.1]),
            );
            match c.l1.lipschitz {
                Some(l) => {
                    let cond = d.l1_condition(l, CHECK_TOLERANCE)?;
                    items.put(
                        "l1.condition",
                        "the L1 condition ‖G‖_L1 (L_g + L_x) < 1, the worst over the ω grid",
                        json!({
                            "g_norm": cond.g_norm,
                            "l_g": cond.l_g,
                            "l_x": cond.l_x,
                            "l_z": cond.l_z,
                            "product": cond.product,
                            "holds": cond.holds,
                            "omega_grid_points": OMEGA_GRID,
                            "tolerance": CHECK_TOLERANCE,
                        }),
                    );
                }
                None => not_shown.push(
                    "the L1 condition: the scenario gives no `lipschitz` to evaluate it with"
                        .to_string(),
                ),
            }
        }
        ControllerConfig::Scalar(c) => {
            let node = ControllerNode::new(c)?;
            let core = node.core();
            let (k_x, k_r) = core.gains();
            items.put(
                "baseline.k_x",
                "k_x of the nominal u = k_x x + k_r r, for the ε in force",
                json!(k_x),
            );
            items.put("baseline.k_r", "k_r", json!(k_r));
            items.put(
                "epsilon",
                "ε the gains are computed with",
                json!(core.epsilon()),
            );
            let (c_e, c_theta) = core.law_coefficients();
            items.put(
                "law.coefficients",
                "Θ̇ = −Φ (c_e e − c_θ Φᵀ Θ): c_e = Γ p g, c_θ = Γ ν p g² / a_m (0 for MRAC)",
                json!({"c_e": c_e, "c_theta": c_theta}),
            );
            items.put("law.theta0", "Θ at the start", json!(core.weights()));
        }
        ControllerConfig::AntiWindup(c) => {
            let node = AntiWindupNode::new(c, period)?;
            let core = node.core();
            let (a_m, b) = core.error_dynamics();
            items.put("law.a_m", "A_m of the error dynamics", rows(a_m));
            items.put("law.b", "B of the error dynamics", rows(b));
            items.put("law.a_m_poles", "poles of A_m, [re, im]", poles(a_m));
            items.put(
                "law.p",
                "P, the solution of A_mᵀ P + P A_m = −Q",
                rows(core.p()),
            );
            items.put("law.k0", "the gains at the start", rows(core.gains()));
            let (a_d, b_d) = core.reference().discrete();
            items.put(
                "reference.a_d",
                "the reference model's zero-order hold A_d",
                rows(a_d),
            );
            items.put("reference.b_d", "B_d", rows(b_d));
        }
        ControllerConfig::Miac(c) => {
            let node = MiacNode::new(c, period)?;
            items.put(
                "model.parameters",
                "the initial model's θ = [a1 … a_na, b1 … b_nb] the design starts from",
                json!(node.design_parameters().collect::<Vec<f64>>()),
            );
            if let Some(rst) = node.rst() {
                let d = rst.design();
                items.put("rst.r", "R(q⁻¹)", json!(d.r.coefficients()));
                items.put("rst.s", "S(q⁻¹)", json!(d.s.coefficients()));
                items.put("rst.t", "T(q⁻¹)", json!(d.t.coefficients()));
                items.put(
                    "rst.closed_loop",
                    "P(q⁻¹), the closed-loop polynomial placed",
                    json!(rst.closed_loop_polynomial().coefficients()),
                );
            }
            if let Some(gpc) = node.gpc() {
                items.put(
                    "gpc.gain",
                    "the GPC gain row applied to the predicted errors",
                    json!(gpc.gain()),
                );
            }
        }
    }
    if matches!(kind, "anti_windup" | "l1") {
        // Their checks bound Γ·T through the law's own sub-steps and are not a single radius.
        not_shown.push(format!(
            "a Γ·T spectral radius: the {kind} controller's check is not one"
        ));
    }
    if let PlantConfig::F16(p) = &s.plant {
        let plant = F16PlantNode::new(p)?;
        let t = plant.trim();
        let named = |names: &[&str], v: &[f64]| -> Value {
            Value::Object(
                names
                    .iter()
                    .zip(v)
                    .map(|(n, x)| ((*n).to_string(), json!(x)))
                    .collect(),
            )
        };
        items.put(
            "plant.trim.state",
            "the F-16's trimmed state",
            named(&STATE_NAMES, &t.state),
        );
        items.put(
            "plant.trim.control",
            "the trimmed controls",
            named(&CONTROL_NAMES, &t.control),
        );
        items.put(
            "plant.trim.residual",
            "the trim's residual",
            json!(t.residual),
        );
        let lin = linearise(
            plant.model(),
            &t.state,
            &t.control,
            &LinearisationConfig::default(),
        )?;
        items.put(
            "plant.linearised.a",
            "∂ẋ/∂x at the trim (central differences)",
            rows(&lin.a),
        );
        items.put("plant.linearised.b", "∂ẋ/∂u at the trim", rows(&lin.b));
    }
    Ok(DesignReport {
        scenario: s.run.name.clone(),
        controller: kind.to_string(),
        period_s: period,
        items: items.0,
        not_shown,
    })
}

/// A value as the text report shows it: numbers to six decimals, anything else as JSON.
fn cell(v: &Value) -> String {
    v.as_f64()
        .map_or_else(|| v.to_string(), |x| format!("{x:.6}"))
}

impl DesignReport {
    /// The report as text.
    #[must_use]
    pub fn render(&self) -> String {
        let mut out = format!(
            "{}: controller {} every {} s\n",
            self.scenario, self.controller, self.period_s
        );
        for i in &self.items {
            out.push_str(&format!("\n{} — {}\n", i.name, i.what));
            match &i.value {
                Value::Array(a) if a.iter().all(Value::is_array) => {
                    for row in a {
                        let cells: Vec<String> =
                            row.as_array().into_iter().flatten().map(cell).collect();
                        out.push_str(&format!("  [{}]\n", cells.join(", ")));
                    }
                }
                Value::Array(a) => {
                    let cells: Vec<String> = a.iter().map(cell).collect();
                    out.push_str(&format!("  [{}]\n", cells.join(", ")));
                }
                Value::Object(o) => {
                    for (k, v) in o {
                        out.push_str(&format!("  {k} = {}\n", cell(v)));
                    }
                }
                v => out.push_str(&format!("  {}\n", cell(v))),
            }
        }
        for n in &self.not_shown {
            out.push_str(&format!("\nnot shown: {n}\n"));
        }
        out
    }
}
