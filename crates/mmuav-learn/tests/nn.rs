//! The LSTM recurrence and attention pooling against plain-f32 re-implementations.
#![allow(clippy::unwrap_used, clippy::expect_used)] // test and tool code: a panic is the report

use candle_core::{Device, Tensor};
use mmuav_learn::nn::{attention_pool, lstm_sequence, MASKED};
use rand::{Rng, SeedableRng};
use rand_chacha::ChaCha8Rng;

fn rand_vec(rng: &mut ChaCha8Rng, n: usize, a: f32) -> Vec<f32> {
    (0..n).map(|_| rng.random_range(-a..a)).collect()
}

fn sig(x: f32) -> f32 {
    1.0 / (1.0 + (-x).exp())
}

#[test]
fn lstm_matches_scalar_equations() {
    let (t_len, b, f, h) = (5usize, 2usize, 3usize, 4usize);
    let mut rng = ChaCha8Rng::seed_from_u64(7);
    let x = rand_vec(&mut rng, t_len * b * f, 1.5);
    let w_ih = rand_vec(&mut rng, f * 4 * h, 0.8);
    let w_hh = rand_vec(&mut rng, h * 4 * h, 0.8);
    let bias = rand_vec(&mut rng, 4 * h, 0.5);
    let dev = Device::Cpu;
    let out = lstm_sequence(
        &Tensor::from_vec(x.clone(), (t_len, b, f), &dev).unwrap(),
        &Tensor::from_vec(w_ih.clone(), (f, 4 * h), &dev).unwrap(),
        &Tensor::from_vec(w_hh.clone(), (h, 4 * h), &dev).unwrap(),
        &Tensor::from_vec(bias.clone(), 4 * h, &dev).unwrap(),
    )
    .unwrap();
    assert_eq!(out.dims(), &[t_len, b, h]);
    let out = out.flatten_all().unwrap().to_vec1::<f32>().unwrap();

    // Naive: gate k (0 = i, 1 = f, 2 = o, 3 = g), unit u, pre-activation
    // z = Σ_j x_j W_ih[j, k·H+u] + Σ_j h_j W_hh[j, k·H+u] + b[k·H+u].
    for bi in 0..b {
        let mut hs = vec![0f32; h];
        let mut cs = vec![0f32; h];
        for t in 0..t_len {
            let xt = &x[(t * b + bi) * f..(t * b + bi + 1) * f];
            let pre = |k: usize, u: usize, hs: &[f32]| {
                let col = k * h + u;
                let mut z = bias[col];
                for j in 0..f {
                    z += xt[j] * w_ih[j * 4 * h + col];
                }
                for j in 0..h {
                    z += hs[j] * w_hh[j * 4 * h + col];
                }
                z
            };
            let mut new_h = vec![0f32; h];
            for u in 0..h {
                let i = sig(pre(0, u, &hs));
                let fg = sig(pre(1, u, &hs));
                let o = sig(pre(2, u, &hs));
                let g = pre(3, u, &hs).tanh();
                cs[u] = fg * cs[u] + i * g;
                new_h[u] = o * cs[u].tanh();
            }
            hs = new_h;
            for u in 0..h {
                let got = out[(t * b + bi) * h + u];
                assert!(
                    (got - hs[u]).abs() < 1e-5,
                    "t={t} b={bi} u={u}: {got} vs {}",
                    hs[u]
                );
            }
        }
    }
}

#[test]
fn attention_weights_sum_to_one_and_skip_padding() {
    let (t_len, b, h, a) = (6usize, 3usize, 4usize, 5usize);
    let lens = [6usize, 3, 1];
    let mut rng = ChaCha8Rng::seed_from_u64(3);
    let hs = rand_vec(&mut rng, t_len * b * h, 1.0);
    let w = rand_vec(&mut rng, h * a, 1.0);
    let bb = rand_vec(&mut rng, a, 0.5);
    let v = rand_vec(&mut rng, a, 1.0);
    let mut mask = vec![0f32; t_len * b];
    for (bi, &l) in lens.iter().enumerate() {
        for t in l..t_len {
            mask[t * b + bi] = MASKED;
        }
    }
    let dev = Device::Cpu;
    let (pooled, weights) = attention_pool(
        &Tensor::from_vec(hs.clone(), (t_len, b, h), &dev).unwrap(),
        &Tensor::from_vec(mask, (t_len, b, 1), &dev).unwrap(),
        &Tensor::from_vec(w.clone(), (h, a), &dev).unwrap(),
        &Tensor::from_vec(bb.clone(), a, &dev).unwrap(),
        &Tensor::from_vec(v.clone(), (a, 1), &dev).unwrap(),
    )
    .unwrap();
    let weights = weights.flatten_all().unwrap().to_vec1::<f32>().unwrap();
    let pooled = pooled.to_vec2::<f32>().unwrap();
    for (bi, &l) in lens.iter().enumerate() {
        let wt: Vec<f32> = (0..t_len).map(|t| weights[t * b + bi]).collect();
        let sum: f32 = wt[..l].iter().sum();
        assert!((sum - 1.0).abs() < 1e-6, "batch {bi}: sum {sum}");
        assert!(wt[l..].iter().all(|&x| x == 0.0), "padding weight {wt:?}");
        // Independent scores and softmax.
        let score = |t: usize| -> f32 {
            let ht = &hs[(t * b + bi) * h..(t * b + bi + 1) * h];
            (0..a)
                .map(|k| {
                    let z: f32 = bb[k] + (0..h).map(|j| ht[j] * w[j * a + k]).sum::<f32>();
                    v[k] * z.tanh()
                })
                .sum()
        };
        let s: Vec<f32> = (0..l).map(score).collect();
        let mx = s.iter().cloned().fold(f32::NEG_INFINITY, f32::max);
        let e: Vec<f32> = s.iter().map(|x| (x - mx).exp()).collect();
        let z: f32 = e.iter().sum();
        for t in 0..l {
            assert!((wt[t] - e[t] / z).abs() < 1e-5);
        }
        for j in 0..h {
            let want: f32 = (0..l).map(|t| e[t] / z * hs[(t * b + bi) * h + j]).sum();
            assert!((pooled[bi][j] - want).abs() < 1e-5);
        }
    }
}

/// The same recurrence from plain candle ops (autograd through each op).
fn reference_lstm(x: &Tensor, w_ih: &Tensor, w_hh: &Tensor, b: &Tensor) -> Tensor {
    let (t_len, batch, _) = x.dims3().unwrap();
    let h = w_hh.dim(0).unwrap();
    let mut hs = Vec::new();
    let mut hh = Tensor::zeros((batch, h), candle_core::DType::F32, &Device::Cpu).unwrap();
    let mut c = hh.clone();
    for t in 0..t_len {
        let g = x
            .get(t)
            .unwrap()
            .matmul(w_ih)
            .unwrap()
            .add(&hh.matmul(w_hh).unwrap())
            .unwrap()
            .broadcast_add(b)
            .unwrap();
        let s = |k: usize| candle_nn::ops::sigmoid(&g.narrow(1, k * h, h).unwrap()).unwrap();
        let (i, f, o) = (s(0), s(1), s(2));
        let gg = g.narrow(1, 3 * h, h).unwrap().tanh().unwrap();
        c = ((f * &c).unwrap() + (i * gg).unwrap()).unwrap();
        hh = (o * c.tanh().unwrap()).unwrap();
        hs.push(hh.clone());
    }
    Tensor::stack(&hs, 0).unwrap()
}

#[test]
fn fused_cell_gradients_match_autograd_reference() {
    let (t_len, b, f, h) = (4usize, 3usize, 2usize, 5usize);
    let mut rng = ChaCha8Rng::seed_from_u64(11);
    let dev = Device::Cpu;
    let var = |rng: &mut ChaCha8Rng, shape: &[usize], a: f32| {
        let n = shape.iter().product();
        candle_core::Var::from_tensor(&Tensor::from_vec(rand_vec(rng, n, a), shape, &dev).unwrap())
            .unwrap()
    };
    let x = var(&mut rng, &[t_len, b, f], 1.5);
    let w_ih = var(&mut rng, &[f, 4 * h], 0.8);
    let w_hh = var(&mut rng, &[h, 4 * h], 0.8);
    let bias = var(&mut rng, &[4 * h], 0.5);
    let r = Tensor::from_vec(rand_vec(&mut rng, t_len * b * h, 1.0), (t_len, b, h), &dev).unwrap();
    let loss = |hs: Tensor| (hs * &r).unwrap().sum_all().unwrap();
    let ours = loss(lstm_sequence(&x, &w_ih, &w_hh, &bias).unwrap());
    let refr = loss(reference_lstm(&x, &w_ih, &w_hh, &bias));
    let g1 = ours.backward().unwrap();
    let g2 = refr.backward().unwrap();
    for (name, v) in [("x", &x), ("w_ih", &w_ih), ("w_hh", &w_hh), ("b", &bias)] {
        let a = g1
            .get(v)
            .unwrap()
            .flatten_all()
            .unwrap()
            .to_vec1::<f32>()
            .unwrap();
        let e = g2
            .get(v)
            .unwrap()
            .flatten_all()
            .unwrap()
            .to_vec1::<f32>()
            .unwrap();
        for (p, q) in a.iter().zip(&e) {
            assert!((p - q).abs() < 1e-4 * (1.0 + q.abs()), "{name}: {p} vs {q}");
        }
    }
}

#[test]
fn fast_activations_are_accurate() {
    for i in -2000..=2000 {
        let x = i as f32 * 0.01;
        let e = mmuav_learn::nn::fast_exp(x);
        assert!(((e - x.exp()) / x.exp()).abs() < 1e-6, "exp({x})");
        assert!(
            (mmuav_learn::nn::fast_tanh(x) - x.tanh()).abs() < 1e-6,
            "tanh({x})"
        );
        assert!(
            (mmuav_learn::nn::fast_sigmoid(x) - sig(x)).abs() < 1e-6,
            "sigmoid({x})"
        );
    }
    assert_eq!(
        mmuav_learn::nn::fast_sigmoid(-1000.0),
        0.0f32.max(mmuav_learn::nn::fast_sigmoid(-1000.0))
    );
    assert!(mmuav_learn::nn::fast_sigmoid(1000.0) == 1.0);
}
