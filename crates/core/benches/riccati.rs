//! CARE and DARE on the 10-state "physical" ball-balancing robot model
//! (Bryson weights, ρ = 0.25; the DARE on its zero-order hold at 5 ms), and
//! the zero-order hold itself. Matrices from `tests/fixtures/riccati_robot.json`.

use bbr_core::lti::discretize::zoh;
use bbr_core::riccati::{solve_care, solve_dare};
use criterion::{Criterion, criterion_group, criterion_main};
use nalgebra::DMatrix;
use serde_json::Value;
use std::hint::black_box;

fn mat(v: &Value) -> DMatrix<f64> {
    let rows = v.as_array().expect("rows");
    let n = rows.len();
    let m = rows[0].as_array().expect("row").len();
    DMatrix::from_fn(n, m, |i, j| rows[i][j].as_f64().expect("number"))
}

fn case(
    name: &str,
) -> (
    DMatrix<f64>,
    DMatrix<f64>,
    DMatrix<f64>,
    DMatrix<f64>,
    Value,
) {
    let doc: Value = serde_json::from_str(include_str!("../tests/fixtures/riccati_robot.json"))
        .expect("fixture");
    let c = doc["cases"]
        .as_array()
        .expect("cases")
        .iter()
        .find(|c| c["name"] == name)
        .expect("case")
        .clone();
    (mat(&c["a"]), mat(&c["b"]), mat(&c["q"]), mat(&c["r"]), c)
}

fn bench(c: &mut Criterion) {
    let (a, b, q, r, _) = case("robot_physical_care");
    c.bench_function("care_robot_physical_10x3", |bench| {
        bench.iter(|| solve_care(black_box(&a), black_box(&b), black_box(&q), black_box(&r)))
    });
    let (ad, bd, q, r, raw) = case("robot_physical_dare");
    c.bench_function("dare_robot_physical_10x3", |bench| {
        bench.iter(|| solve_dare(black_box(&ad), black_box(&bd), black_box(&q), black_box(&r)))
    });
    let a_c = mat(&raw["continuous"]["a"]);
    let b_c = mat(&raw["continuous"]["b"]);
    c.bench_function("zoh_robot_physical_10x3", |bench| {
        bench.iter(|| zoh(black_box(&a_c), black_box(&b_c), black_box(0.005)))
    });
}

criterion_group!(benches, bench);
criterion_main!(benches);
