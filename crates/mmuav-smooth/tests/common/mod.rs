//! The scipy `splrep`/`splev` fixture (`fixtures/splrep_cases.json`, written by
//! `fixtures/gen_splrep.py`), shared by the port's and splinefit's parity tests.
#![allow(dead_code)]

use serde::Deserialize;

/// One case: the input, scipy's fit (knots `t`, coefficients `c`, `fp`, `ier`) and scipy's
/// values `ye` at `xe` (inside and 5 % beyond the data).
#[derive(Deserialize)]
pub struct Case {
    pub name: String,
    pub k: usize,
    pub s: f64,
    pub x: Vec<f64>,
    pub y: Vec<f64>,
    pub w: Option<Vec<f64>>,
    pub t: Vec<f64>,
    pub c: Vec<f64>,
    pub fp: f64,
    pub ier: i32,
    pub xe: Vec<f64>,
    pub ye: Vec<f64>,
}

#[derive(Deserialize)]
pub struct Fixture {
    /// The scipy version that wrote it.
    pub scipy: String,
    pub cases: Vec<Case>,
}

pub fn fixture() -> Fixture {
    serde_json::from_str(include_str!("../fixtures/splrep_cases.json")).expect("fixture parses")
}
