//! The seed method's LSTM file handling and arithmetic: the shipped `.pth` and its
//! safetensors twin give the same model, other networks' state_dicts and broken files are
//! named errors, and one step follows PyTorch's documented gate order (i, f, g, o).
#![allow(clippy::unwrap_used, clippy::expect_used)] // test code: a panic is the report

use std::path::{Path, PathBuf};

use candle_core::{Device, Tensor};
use mmuav_learn::seed::{seed_tensor_names, SeedLstm, SEED_HIDDEN};
use mmuav_learn::LearnError;

fn seed_file(name: &str) -> PathBuf {
    let p = Path::new(env!("CARGO_MANIFEST_DIR"))
        .join("../../../shared/data/seed-reference")
        .join(name);
    assert!(p.is_file(), "{} is missing", p.display());
    p
}

/// A safetensors file of the named tensors (zeros of each shape).
fn safetensors_of(dir: &Path, tensors: &[(&str, Vec<usize>)]) -> PathBuf {
    let map: std::collections::HashMap<String, Tensor> = tensors
        .iter()
        .map(|(n, s)| {
            (
                n.to_string(),
                Tensor::zeros(s.clone(), candle_core::DType::F32, &Device::Cpu).unwrap(),
            )
        })
        .collect();
    let p = dir.join("w.safetensors");
    candle_core::safetensors::save(&map, &p).unwrap();
    p
}

#[test]
fn pth_and_safetensors_give_the_same_model_and_it_round_trips() {
    let a = SeedLstm::load(&seed_file("lstm_model.pth")).unwrap();
    let b = SeedLstm::load(&seed_file("lstm_model.safetensors")).unwrap();
    assert_eq!(a, b);
    let d = tempfile::tempdir().unwrap();
    let p = d.path().join("again.safetensors");
    a.save(&p).unwrap();
    assert_eq!(SeedLstm::load(&p).unwrap(), a);
    // The shipped weights are not trivial: some window of real features is called the UAV
    // and some not is beyond this test; the logits differ between two inputs at least.
    let x = [[1.0f32, 2.0, 3.0, 0.1, 0.1, 0.1, 0.3, 0.3, 0.3]; 20];
    let y = [[30.0f32, -20.0, 0.0, 2.0, 2.0, 0.5, 8.0, 8.0, 2.0]; 20];
    assert_ne!(a.logits(&x), a.logits(&y));
}

#[test]
fn other_networks_and_wrong_shapes_are_refused_with_the_file_named() {
    let d = tempfile::tempdir().unwrap();
    // Another architecture's state_dict.
    let p = safetensors_of(
        d.path(),
        &[("conv1.weight", vec![8, 3, 3, 3]), ("conv1.bias", vec![8])],
    );
    let e = SeedLstm::load(&p).unwrap_err();
    let msg = e.to_string();
    assert!(msg.contains(&p.display().to_string()), "{msg}");
    assert!(msg.contains("conv1"), "{msg}");
    // The right names, one tensor of the wrong shape (a 128-unit LSTM).
    let mut names: Vec<(&str, Vec<usize>)> = seed_tensor_names().to_vec();
    names[1].1 = vec![4 * SEED_HIDDEN, 128];
    let p = safetensors_of(d.path(), &names);
    match SeedLstm::load(&p).unwrap_err() {
        LearnError::BadTensor {
            path, name, found, ..
        } => {
            assert_eq!(path, p);
            assert_eq!(name, "lstm.weight_hh_l0");
            assert_eq!(found, vec![256, 128]);
        }
        e => panic!("{e}"),
    }
    // One tensor missing.
    let names: Vec<(&str, Vec<usize>)> = seed_tensor_names().into_iter().skip(1).collect();
    let p = safetensors_of(d.path(), &names);
    match SeedLstm::load(&p).unwrap_err() {
        LearnError::MissingTensor { path, name } => {
            assert_eq!(path, p);
            assert_eq!(name, "lstm.weight_ih_l0");
        }
        e => panic!("{e}"),
    }
    // A truncated .pth and a file of garbage.
    let bytes = std::fs::read(seed_file("lstm_model.pth")).unwrap();
    let p = d.path().join("cut.pth");
    std::fs::write(&p, &bytes[..bytes.len() / 2]).unwrap();
    let msg = SeedLstm::load(&p).unwrap_err().to_string();
    assert!(msg.contains("cut.pth"), "{msg}");
    let p = d.path().join("junk.safetensors");
    std::fs::write(&p, b"not a safetensors file").unwrap();
    let msg = SeedLstm::load(&p).unwrap_err().to_string();
    assert!(msg.contains("junk.safetensors"), "{msg}");
    assert!(SeedLstm::load(&d.path().join("absent.pth")).is_err());
}

#[test]
fn one_step_follows_pytorchs_gate_order() {
    // Zero weights; the biases of unit 0 set the four gates of its first step, and the
    // second logit reads h[0]. PyTorch orders the gate blocks input, forget, cell, output.
    let g = 4 * SEED_HIDDEN;
    let mut m = SeedLstm {
        w_ih: vec![0.0; g * 9],
        w_hh: vec![0.0; g * SEED_HIDDEN],
        b_ih: vec![0.0; g],
        b_hh: vec![0.0; g],
        fc_w: vec![0.0; 2 * SEED_HIDDEN],
        fc_b: vec![0.0; 2],
    };
    let (i, f, c, o) = (0.3f64, -5.0f64, 0.8f64, 1.2f64);
    // Split each pre-activation between the two biases and an input weight, as PyTorch sums
    // all three.
    m.b_ih[0] = (i / 2.0) as f32;
    m.b_hh[0] = (i / 2.0) as f32;
    m.b_ih[SEED_HIDDEN] = f as f32;
    m.b_ih[2 * SEED_HIDDEN] = c as f32;
    m.w_ih[3 * SEED_HIDDEN * 9] = o as f32; // unit 0 of the output block, input feature 0
    m.fc_w[SEED_HIDDEN] = 1.0;
    let sig = |x: f64| 1.0 / (1.0 + (-x).exp());
    // One step from zero state with x[0] = 1.
    let c1 = sig(i) * c.tanh();
    let h1 = sig(o) * c1.tanh();
    let x = [[1.0f32, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0]];
    let l = m.logits(&x);
    assert_eq!(l[0], 0.0);
    assert!((f64::from(l[1]) - h1).abs() < 1e-6, "{} vs {h1}", l[1]);
    // A second step keeps sig(f) of the cell: with f = -5 almost nothing.
    let c2 = sig(f) * c1 + sig(i) * c.tanh();
    let h2 = sig(o) * c2.tanh();
    let l = m.logits(&[x[0], x[0]]);
    assert!((f64::from(l[1]) - h2).abs() < 1e-6, "{} vs {h2}", l[1]);
    // Class 1 wins only when strictly above class 0.
    assert!(m.is_uav(&x));
    m.fc_b[0] = l[1] + 1.0;
    assert!(!m.is_uav(&[x[0], x[0]]));
}
