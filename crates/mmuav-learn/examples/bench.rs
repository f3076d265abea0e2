//! Timings: hand-written LSTM vs candle-nn's, classifier and centre-regressor training and
//! inference on synthetic data. Run with
//! `cargo run -p mmuav-learn --release --example bench` (set RAYON_NUM_THREADS=1 for one core).
#![allow(clippy::unwrap_used, clippy::expect_used)] // test and tool code: a panic is the report

#[path = "../tests/common/mod.rs"]
mod common;

use std::time::Instant;

use candle_core::{DType, Device, Tensor};
use candle_nn::rnn::{LSTMConfig, RNN};
use mmuav_core::features::ClusterSeq;
use mmuav_core::Point;
use mmuav_learn::nn::lstm_sequence;
use mmuav_learn::{
    CentreConfig, CentreRegressor, CentreTrainConfig, Classifier, ClassifierConfig,
    ClassifierTrainConfig, TrainEvent,
};

fn time<T>(reps: usize, mut f: impl FnMut() -> T) -> f64 {
    let _ = f();
    let t0 = Instant::now();
    for _ in 0..reps {
        std::hint::black_box(f());
    }
    t0.elapsed().as_secs_f64() * 1e3 / reps as f64
}

fn main() -> Result<(), Box<dyn std::error::Error>> {
    let what: Vec<String> = std::env::args().skip(1).collect();
    let want = |w: &str| what.is_empty() || what.iter().any(|a| a == w);
    let dev = Device::Cpu;
    let (t_len, b, f) = (20usize, 300usize, 16usize);
    for h in [32usize, 64] {
        if !want("lstm") {
            break;
        }
        let x = Tensor::randn(0f32, 1.0, (t_len, b, f), &dev)?;
        let w_ih = Tensor::randn(0f32, 0.2, (f, 4 * h), &dev)?;
        let w_hh = Tensor::randn(0f32, 0.2, (h, 4 * h), &dev)?;
        let bias = Tensor::zeros(4 * h, DType::F32, &dev)?;
        let ours = time(50, || lstm_sequence(&x, &w_ih, &w_hh, &bias));
        let vm = candle_nn::VarMap::new();
        let vb = candle_nn::VarBuilder::from_varmap(&vm, DType::F32, &dev);
        let lstm = candle_nn::lstm(f, h, LSTMConfig::default(), vb)?;
        let xb = x.transpose(0, 1)?.contiguous()?; // [B, T, F]
        let theirs = time(50, || -> candle_core::Result<Tensor> {
            let states = lstm.seq(&xb)?;
            lstm.states_to_tensor(&states)
        });
        println!("LSTM forward T={t_len} B={b} H={h}: ours {ours:.2} ms, candle-nn {theirs:.2} ms");
    }

    let data = common::cluster_dataset(11, 4000);
    for (name, cfg) in [
        ("default", ClassifierConfig::default()),
        ("original", ClassifierConfig::original()),
    ] {
        if !want(&format!("cls-{name}")) {
            continue;
        }
        let t0 = Instant::now();
        let mut last = String::new();
        let mut epochs = 0;
        let clf = Classifier::fit(&data, &cfg, &ClassifierTrainConfig::default(), &mut |e| {
            if let TrainEvent::Epoch(r) = e {
                epochs = r.epoch;
                last = format!("{r:?}");
            }
        })?;
        let train_s = t0.elapsed().as_secs_f64();
        let test = common::cluster_dataset(99, 2000);
        let seqs: Vec<ClusterSeq> = test.iter().map(|s| s.0.clone()).collect();
        let p = clf.predict(&seqs)?;
        let acc = p
            .iter()
            .zip(&test)
            .filter(|(p, s)| (**p >= 0.5) == s.1)
            .count() as f64
            / test.len() as f64;
        let batch: Vec<ClusterSeq> = seqs[..300].to_vec();
        let inf = time(20, || clf.predict(&batch));
        println!("classifier {name}: {} samples, {epochs} epochs in {train_s:.1} s; test acc {acc:.4}; predict 300 seqs: {inf:.2} ms", data.len());
        println!("  last epoch: {last}");
    }

    if !want("centre") {
        return Ok(());
    }
    let cdata = common::centre_dataset(5, 4000);
    let t0 = Instant::now();
    let mut last = String::new();
    let reg = CentreRegressor::fit(
        &cdata,
        &CentreConfig::default(),
        &CentreTrainConfig::default(),
        &mut |e| {
            if let TrainEvent::Epoch(r) = e {
                last = format!("{r:?}");
            }
        },
    )?;
    let train_s = t0.elapsed().as_secs_f64();
    let test = common::centre_dataset(6, 1000);
    let refs: Vec<&[Point]> = test.iter().map(|s| s.0.as_slice()).collect();
    let off = reg.predict(&refs)?;
    let (mut e_net, mut e_mean) = (0.0, 0.0);
    for (o, (_, t)) in off.iter().zip(&test) {
        e_net += (o - t).norm();
        e_mean += t.norm();
    }
    let inf = time(20, || reg.predict(&refs[..300]));
    println!(
        "centre: train {train_s:.1} s; mean error mean {:.3} m, regressed {:.3} m; predict 300: {inf:.2} ms",
        e_mean / test.len() as f64,
        e_net / test.len() as f64
    );
    println!("  last epoch: {last}");
    Ok(())
}
