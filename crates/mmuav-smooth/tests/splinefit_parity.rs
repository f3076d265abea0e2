use serde::Deserialize;
use splinefit::{evaluate::evaluate, SplineCurveFit};

#[derive(Deserialize)]
struct Case {
    name: String,
    k: usize,
    s: f64,
    x: Vec<f64>,
    y: Vec<f64>,
    w: Option<Vec<f64>>,
    t: Vec<f64>,
    c: Vec<f64>,
    fp: f64,
    ier: i32,
    xe: Vec<f64>,
    ye: Vec<f64>,
}

#[derive(Deserialize)]
struct Fixture {
    cases: Vec<Case>,
}

fn run<const K: usize>(case: &Case) -> Result<(Vec<f64>, Vec<f64>, Vec<f64>, Vec<f64>), String> {
    let mut b = SplineCurveFit::<K>::new(case.x.clone(), case.y.clone());
    if let Some(w) = &case.w {
        b = b.set_weights(w.clone()).map_err(|e| e.to_string())?;
    }
    let m = case.x.len() as f64;
    let sp = if case.s == 0.0 {
        b.interpolating_spline()
    } else {
        b.smoothing_spline((case.s / m).sqrt())
    }
    .map_err(|e| e.to_string())?;
    let ye: Vec<f64> = case
        .xe
        .iter()
        .map(|&x| evaluate(&sp, &[x]).unwrap()[0])
        .collect();
    let yd = evaluate(&sp, &case.x).unwrap();
    Ok((sp.t.clone(), sp.c.clone(), ye, yd))
}

#[test]
fn probe() {
    let fx: Fixture = serde_json::from_str(include_str!("fixtures/splrep_cases.json")).unwrap();
    for case in &fx.cases {
        let r = match case.k {
            1 => run::<1>(case),
            2 => run::<2>(case),
            3 => run::<3>(case),
            4 => run::<4>(case),
            5 => run::<5>(case),
            _ => unreachable!(),
        };
        let (t, c, ye, yd) = match r {
            Ok(v) => v,
            Err(e) => {
                println!("{:<18} ERR {e}", case.name);
                continue;
            }
        };
        let span = case.x[case.x.len() - 1] - case.x[0];
        let (x0, x1) = (case.x[0], case.x[case.x.len() - 1]);
        let kd = if t.len() == case.t.len() {
            t.iter()
                .zip(&case.t)
                .map(|(a, b)| (a - b).abs() / span)
                .fold(0.0, f64::max)
        } else {
            f64::NAN
        };
        let cs = case.c.iter().fold(0.0f64, |m, v| m.max(v.abs()));
        let cd = c
            .iter()
            .zip(&case.c)
            .map(|(a, b)| (a - b).abs() / cs)
            .fold(0.0, f64::max);
        let ys = case.ye.iter().fold(0.0f64, |m, v| m.max(v.abs()));
        let mut vin = 0.0f64;
        let mut vout = 0.0f64;
        for ((&x, &g), &want) in case.xe.iter().zip(&ye).zip(&case.ye) {
            let d = (g - want).abs() / ys;
            if x >= x0 && x <= x1 {
                vin = vin.max(d)
            } else {
                vout = vout.max(d)
            }
        }
        let w1 = vec![1.0; case.x.len()];
        let w = case.w.as_ref().unwrap_or(&w1);
        let fp: f64 = yd
            .iter()
            .zip(&case.y)
            .zip(w)
            .map(|((g, y), w)| (w * (y - g)).powi(2))
            .sum();
        println!(
            "{:<18} n {:>2}/{:>2} knot {kd:.1e} coef {cd:.1e} in {vin:.1e} out {vout:.1e} fp {:.1e} ier {}",
            case.name, t.len(), case.t.len(), (fp - case.fp).abs() / case.fp.max(1e-9), case.ier
        );
    }
}
