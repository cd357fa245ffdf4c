//! F-16 tables: the book's interpolation rules and the refusal of malformed table files.
use aeroloop_components::f16::engine::thrust;
use aeroloop_components::f16::tables::{interp1, interp2, EMBEDDED_TABLES};
use aeroloop_components::f16::{F16Data, TableError};

fn data() -> F16Data {
    match F16Data::embedded() {
        Ok(d) => d,
        Err(e) => panic!("embedded tables must parse: {e}"),
    }
}

/// Asserts `got` equals `want` to 1e-12, naming the case.
fn check(case: &str, got: f64, want: f64) {
    println!("{case}: {got:.6} (want {want:.6})");
    assert!((got - want).abs() < 1e-12, "{case}: got {got}, want {want}");
}

#[test]
fn breakpoints_hit_table_values() {
    let d = data();
    check("CX(-10,-24)", d.cx(-10.0, -24.0), -0.099);
    check("CX(45,24)", d.cx(45.0, 24.0), 0.04);
    check("CX(10,0)", d.cx(10.0, 0.0), 0.032);
    check("CM(20,12)", d.cm(20.0, 12.0), -0.097);
    check("CZ(15,0,0)", d.cz(15.0, 0.0, 0.0), -1.053);
    check("CL(25,+15)", d.cl(25.0, 15.0), -0.049);
    check("CN(0,+30)", d.cn(0.0, 30.0), 0.106);
    check("DLDA(10,-20)", d.dlda(10.0, -20.0), -0.05);
    check("DNDR(40,30)", d.dndr(40.0, 30.0), -0.025);
    check("Cmq(0)", d.damping(0.0).cmq, -5.23);
    check("CZq(45)", d.damping(45.0).czq, -35.3);
    check(
        "thrust mil(10k ft, M0.6)",
        thrust(&d, 50.0, 10_000.0, 0.6),
        9839.0,
    );
    check(
        "thrust idle(50k ft, M1)",
        thrust(&d, 0.0, 50_000.0, 1.0),
        700.0,
    );
}

#[test]
fn linear_between_breakpoints() {
    let d = data();
    check("CZ(2.5)", d.cz(2.5, 0.0, 0.0), (-0.1 - 0.416) / 2.0);
    // Bilinear: the mean of the four corners at the cell centre.
    let cx = (-0.021 - 0.004 - 0.039 - 0.025) / 4.0;
    check("CX(2.5,6)", d.cx(2.5, 6.0), cx);
    check("Clp(7)", d.damping(7.0).clp, -0.42 + 0.4 * (-0.383 + 0.42));
    // Thrust, half-way in altitude and Mach.
    let mil = (12680.0 + 9150.0 + 12680.0 + 9150.0) / 4.0;
    check("thrust mil(5k, M0.1)", thrust(&d, 50.0, 5_000.0, 0.1), mil);
    // Generic routines.
    check(
        "interp1",
        interp1(&[0.0, 1.0, 3.0], &[0.0, 2.0, 3.0], 2.0),
        2.5,
    );
    let g = [[0.0, 1.0], [2.0, 3.0]];
    check(
        "interp2",
        interp2(&[0.0, 1.0], &[0.0, 1.0], &g, 0.5, 0.25),
        1.25,
    );
}

#[test]
fn extrapolation_beyond_the_ends_uses_the_end_intervals() {
    let d = data();
    // α = 50: two end intervals past 40 → CZ(40) + 2 (CZ(45) − CZ(40)).
    check(
        "CZ(50)",
        d.cz(50.0, 0.0, 0.0),
        -2.248 + 2.0 * (-2.229 + 2.248),
    );
    // α = −15: one interval below −10 along (−10, −5).
    check("CZ(-15)", d.cz(-15.0, 0.0, 0.0), 0.77 + (0.77 - 0.241));
    // Elevator 30 (beyond 24) at α = 0: CX(0,24) + 0.5 (CX(0,24) − CX(0,12)).
    check("CX(0,30)", d.cx(0.0, 30.0), -0.076 + 0.5 * (-0.076 + 0.039));
    // |β| = 35 beyond 30 on the CL table, α = 0: 2 × (30-row) − (25-row) at half weight.
    check("CL(0,35)", d.cl(0.0, 35.0), -0.023 + (-0.023 + 0.023));
    check("CN(0,35)", d.cn(0.0, 35.0), 0.106 + (0.106 - 0.093));
    // Damping beyond α = 45.
    check("Cmq(50)", d.damping(50.0).cmq, -6.0 + (-6.0 + 6.6));
    // Thrust above 50,000 ft and Mach 1 (corner cell extrapolated in both directions).
    let t = thrust(&d, 100.0, 55_000.0, 1.1);
    let (a, b, c, e) = (8642.0, 5057.0, 6860.0, 3950.0); // (M1, 40k) (M1, 50k) (M0.8, 40k) (M0.8, 50k)
    let at_m1 = b + 0.5 * (b - a);
    let at_m08 = e + 0.5 * (e - c);
    check("thrust max(55k, M1.1)", t, at_m1 + 0.5 * (at_m1 - at_m08));
}

#[test]
fn rolling_and_yawing_tables_are_odd_in_beta() {
    let d = data();
    for alpha in [-7.0, 2.0, 13.0, 33.0] {
        for beta in [2.0, 8.0, 17.5, 29.0] {
            check("CL odd", d.cl(alpha, -beta), -d.cl(alpha, beta));
            check("CN odd", d.cn(alpha, -beta), -d.cn(alpha, beta));
        }
    }
    check("CL(0,0)", d.cl(0.0, 0.0), 0.0);
    check("CN(5,-5)", d.cn(5.0, -5.0), -0.019);
}

fn refused(text: &str) -> TableError {
    match F16Data::from_toml_str(text) {
        Ok(_) => panic!("a malformed table file was accepted"),
        Err(e) => {
            println!("refused: {e}");
            e
        }
    }
}

#[test]
fn a_table_of_the_wrong_shape_is_refused_naming_it() {
    // One value short in the third CX row.
    let text = EMBEDDED_TABLES.replacen(
        "[-0.022, -0.02, -0.021, -0.004, 0.032,",
        "[-0.022, -0.02, -0.021, 0.032,",
        1,
    );
    assert_ne!(text, EMBEDDED_TABLES);
    let e = refused(&text);
    assert!(matches!(&e, TableError::Shape { table, .. } if table == "cx.data[2]"));
    assert!(e.to_string().contains("12 values"), "{e}");
    assert!(e.to_string().contains("11 values"), "{e}");

    // A missing row of the CM table.
    let row = "  [-0.259, -0.202, -0.184, -0.193, -0.199, -0.15, -0.16, -0.167, -0.104, -0.076, -0.041, -0.005],\n";
    let text = EMBEDDED_TABLES.replacen(row, "", 1);
    assert_ne!(text, EMBEDDED_TABLES);
    let e = refused(&text);
    assert!(
        matches!(&e, TableError::Shape { table, found, .. } if table == "cm" && found == "4 rows")
    );

    // A short axis.
    let text = EMBEDDED_TABLES.replacen(
        "mach = [0.0, 0.2, 0.4, 0.6, 0.8, 1.0]",
        "mach = [0.0, 0.2]",
        1,
    );
    let e = refused(&text);
    assert!(matches!(&e, TableError::Shape { table, .. } if table == "axes.mach"));
}

#[test]
fn other_malformed_files_are_refused_with_clear_messages() {
    // Rows named after the wrong axis.
    let text = EMBEDDED_TABLES.replacen(
        "[cx]\n# axial force coefficient CX(alpha, elevator)\nrows = \"elevator_deg\"",
        "[cx]\nrows = \"beta_deg\"",
        1,
    );
    assert_ne!(text, EMBEDDED_TABLES);
    let e = refused(&text);
    assert!(matches!(e, TableError::WrongAxis { which: "rows", .. }));
    // Breakpoints out of order.
    let text = EMBEDDED_TABLES.replacen(
        "elevator_deg = [-24.0, -12.0, 0.0,",
        "elevator_deg = [-24.0, 0.0, -12.0,",
        1,
    );
    assert!(matches!(refused(&text), TableError::Breakpoints { .. }));
    // An unknown key (a typo) is not silently ignored.
    let text = EMBEDDED_TABLES.replacen("weight_lbf = 20500.0", "weight_lb = 20500.0", 1);
    let e = refused(&text);
    assert!(matches!(&e, TableError::Parse(m) if m.contains("weight_lb")));
    // A negative weight.
    let text = EMBEDDED_TABLES.replacen("weight_lbf = 20500.0", "weight_lbf = -1.0", 1);
    assert!(matches!(refused(&text), TableError::Value { .. }));
    // Not TOML at all.
    assert!(matches!(refused("[axes"), TableError::Parse(_)));
}
