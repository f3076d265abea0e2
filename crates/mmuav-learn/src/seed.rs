//! The public code's cluster classifier: a plain `LSTM(9 → 64)` and a `Linear(64 → 2)` on the
//! last step, argmax, class 1 the UAV (`../shared/docs/seed-method.md`, § 2).
//!
//! [`SeedLstm`] holds the weights in PyTorch's layout and names (`lstm.weight_ih_l0` `[256, 9]`,
//! `lstm.weight_hh_l0` `[256, 64]`, `lstm.bias_ih_l0`, `lstm.bias_hh_l0` `[256]`, `fc.weight`
//! `[2, 64]`, `fc.bias` `[2]`; gate order i, f, g, o), read from a `.pth` state_dict
//! ([`crate::pth`]) or a safetensors file of the same names, and written as safetensors under
//! those names, so a file trained here loads in PyTorch and the other way round.
//!
//! Inference is a hand-written f32 loop with exact `exp`/`tanh`, not the candle layer of
//! [`crate::nn::lstm`]: that one uses fast approximations of both and PyTorch's other gate order,
//! and the point of this model is to reproduce the public code's verdicts. A window has a few
//! clusters of at most 20 steps, so the loop costs microseconds.

use std::path::{Path, PathBuf};

use candle_core::{Device, Tensor};

use crate::error::{LearnError, Result};
use crate::pth::StateTensor;

/// Features per step: mean, population standard deviation and range of x, y, z.
pub const SEED_INPUT: usize = 9;
/// Hidden units of the public code's LSTM.
pub const SEED_HIDDEN: usize = 64;
/// Classes: 0 background, 1 UAV.
pub const SEED_CLASSES: usize = 2;

/// The tensor names of the public code's state_dict, with their shapes.
pub fn seed_tensor_names() -> [(&'static str, Vec<usize>); 6] {
    let g = 4 * SEED_HIDDEN;
    [
        ("lstm.weight_ih_l0", vec![g, SEED_INPUT]),
        ("lstm.weight_hh_l0", vec![g, SEED_HIDDEN]),
        ("lstm.bias_ih_l0", vec![g]),
        ("lstm.bias_hh_l0", vec![g]),
        ("fc.weight", vec![SEED_CLASSES, SEED_HIDDEN]),
        ("fc.bias", vec![SEED_CLASSES]),
    ]
}

/// The public code's LSTM classifier, weights in PyTorch's row-major layout.
#[derive(Debug, Clone, PartialEq)]
pub struct SeedLstm {
    /// `[4H, F]`, gate blocks i, f, g, o.
    pub w_ih: Vec<f32>,
    /// `[4H, H]`.
    pub w_hh: Vec<f32>,
    /// `[4H]`.
    pub b_ih: Vec<f32>,
    /// `[4H]`.
    pub b_hh: Vec<f32>,
    /// `[2, H]`.
    pub fc_w: Vec<f32>,
    /// `[2]`.
    pub fc_b: Vec<f32>,
}

fn sigmoid(x: f32) -> f32 {
    1.0 / (1.0 + (-x).exp())
}

impl SeedLstm {
    /// Builds the model from named tensors (a state_dict read from `path`, which errors
    /// name). Every one of the six tensors must be there with its shape, and nothing else:
    /// a state_dict of another architecture is refused, naming what differs.
    pub fn from_named(mut named: Vec<(String, StateTensor)>, path: &Path) -> Result<Self> {
        let expected = seed_tensor_names();
        if let Some((extra, _)) = named
            .iter()
            .find(|(n, _)| !expected.iter().any(|(e, _)| e == n))
        {
            return Err(LearnError::Config(format!(
                "{}: tensor {extra:?} is not part of the public code's LSTM(9, 64) + Linear(64, 2) \
                 (expected {}): a state_dict of another network",
                path.display(),
                expected.map(|(n, _)| n).join(", ")
            )));
        }
        let mut take = |name: &str, shape: &[usize]| -> Result<Vec<f32>> {
            let i = named.iter().position(|(n, _)| n == name).ok_or_else(|| {
                LearnError::MissingTensor {
                    path: path.to_path_buf(),
                    name: name.to_string(),
                }
            })?;
            let (_, t) = named.swap_remove(i);
            if t.shape != shape || t.data.len() != shape.iter().product::<usize>() {
                return Err(LearnError::BadTensor {
                    path: path.to_path_buf(),
                    name: name.to_string(),
                    found: t.shape,
                    expected: shape.to_vec(),
                });
            }
            if let Some(j) = t.data.iter().position(|v| !v.is_finite()) {
                return Err(LearnError::Config(format!(
                    "{}: tensor {name:?} holds a non-finite value at element {j}",
                    path.display()
                )));
            }
            Ok(t.data)
        };
        let [a, b, c, d, e, f] = expected;
        Ok(Self {
            w_ih: take(a.0, &a.1)?,
            w_hh: take(b.0, &b.1)?,
            b_ih: take(c.0, &c.1)?,
            b_hh: take(d.0, &d.1)?,
            fc_w: take(e.0, &e.1)?,
            fc_b: take(f.0, &f.1)?,
        })
    }

    /// Reads a weights file: safetensors when its name ends in `.safetensors`, else a PyTorch
    /// `.pth` state_dict (legacy stream or zip).
    pub fn load(path: &Path) -> Result<Self> {
        let is_safetensors = path
            .extension()
            .is_some_and(|e| e.eq_ignore_ascii_case("safetensors"));
        let named = if is_safetensors {
            let bytes = std::fs::read(path).map_err(|source| LearnError::Io {
                path: path.to_path_buf(),
                source,
            })?;
            read_safetensors(&bytes, path)?
        } else {
            crate::pth::read_state_dict(path)?
        };
        Self::from_named(named, path)
    }

    /// Reads the model from safetensors bytes (`path` names them in errors).
    pub fn from_safetensors(bytes: &[u8], path: &Path) -> Result<Self> {
        Self::from_named(read_safetensors(bytes, path)?, path)
    }

    /// The weights as named tensors, in PyTorch's names and layout.
    pub fn named(&self) -> Vec<(&'static str, Vec<usize>, &[f32])> {
        let [a, b, c, d, e, f] = seed_tensor_names();
        vec![
            (a.0, a.1, &self.w_ih[..]),
            (b.0, b.1, &self.w_hh[..]),
            (c.0, c.1, &self.b_ih[..]),
            (d.0, d.1, &self.b_hh[..]),
            (e.0, e.1, &self.fc_w[..]),
            (f.0, f.1, &self.fc_b[..]),
        ]
    }

    /// Saves the weights as safetensors under PyTorch's names, atomically.
    pub fn save(&self, path: &Path) -> Result<()> {
        let tensors = self
            .named()
            .into_iter()
            .map(|(n, shape, data)| Ok((n, Tensor::from_slice(data, shape, &Device::Cpu)?)))
            .collect::<Result<Vec<_>>>()?;
        let refs: Vec<(&str, &Tensor)> = tensors.iter().map(|(n, t)| (*n, t)).collect();
        crate::store::save_tensors(path, &refs)
    }

    /// The two logits of one cluster's feature sequence (`[T][9]`, T ≥ 1), from a zero
    /// initial state, as PyTorch computes them: `gates = W_ih x + b_ih + W_hh h + b_hh`,
    /// `c = σ(f) c + σ(i) tanh(g)`, `h = σ(o) tanh(c)`, logits `= W_fc h_T + b_fc`.
    pub fn logits(&self, seq: &[[f32; SEED_INPUT]]) -> [f32; SEED_CLASSES] {
        self.logits_many(&[seq])[0]
    }

    /// [`SeedLstm::logits`] of many sequences. The weights are transposed once for the lot, so
    /// that every step is a run of contiguous multiply-adds over the 256 gates (which the
    /// compiler vectorises); the sums run in another order than PyTorch's, which moves a
    /// logit by float rounding only.
    pub fn logits_many(&self, seqs: &[&[[f32; SEED_INPUT]]]) -> Vec<[f32; SEED_CLASSES]> {
        const G: usize = 4 * SEED_HIDDEN;
        let h_n = SEED_HIDDEN;
        let transpose = |w: &[f32], cols: usize| -> Vec<f32> {
            let mut t = vec![0f32; w.len()];
            for (r, row) in w.chunks_exact(cols).enumerate() {
                for (c, v) in row.iter().enumerate() {
                    t[c * G + r] = *v;
                }
            }
            t
        };
        let w_ih_t = transpose(&self.w_ih, SEED_INPUT);
        let w_hh_t = transpose(&self.w_hh, h_n);
        let bias: Vec<f32> = self
            .b_ih
            .iter()
            .zip(&self.b_hh)
            .map(|(a, b)| a + b)
            .collect();
        let mut out = Vec::with_capacity(seqs.len());
        let mut gates = vec![0f32; G];
        for seq in seqs {
            let mut h = [0f32; SEED_HIDDEN];
            let mut c = [0f32; SEED_HIDDEN];
            for x in seq.iter() {
                gates.copy_from_slice(&bias);
                for (xv, col) in x.iter().zip(w_ih_t.chunks_exact(G)) {
                    for (g, w) in gates.iter_mut().zip(col) {
                        *g += xv * w;
                    }
                }
                for (hv, col) in h.iter().zip(w_hh_t.chunks_exact(G)) {
                    if *hv != 0.0 {
                        for (g, w) in gates.iter_mut().zip(col) {
                            *g += hv * w;
                        }
                    }
                }
                for u in 0..h_n {
                    let i = sigmoid(gates[u]);
                    let f = sigmoid(gates[h_n + u]);
                    let g = gates[2 * h_n + u].tanh();
                    let o = sigmoid(gates[3 * h_n + u]);
                    c[u] = f * c[u] + i * g;
                    h[u] = o * c[u].tanh();
                }
            }
            let mut l = [0f32; SEED_CLASSES];
            for (k, o) in l.iter_mut().enumerate() {
                let w = &self.fc_w[k * h_n..(k + 1) * h_n];
                *o = w.iter().zip(&h).map(|(w, v)| w * v).sum::<f32>() + self.fc_b[k];
            }
            out.push(l);
        }
        out
    }

    /// Whether the argmax is class 1 (the UAV). A tie goes to class 0, as `torch.max` returns
    /// the first maximum.
    pub fn is_uav(&self, seq: &[[f32; SEED_INPUT]]) -> bool {
        let [l0, l1] = self.logits(seq);
        l1 > l0
    }
}

/// Named tensors of a safetensors file, converted to f32 row-major.
fn read_safetensors(bytes: &[u8], path: &Path) -> Result<Vec<(String, StateTensor)>> {
    let bad = |msg: String| LearnError::Safetensors {
        path: PathBuf::from(path),
        msg,
    };
    let map = candle_core::safetensors::load_buffer(bytes, &Device::Cpu)
        .map_err(|e| bad(e.to_string()))?;
    let mut out: Vec<(String, StateTensor)> = map
        .into_iter()
        .map(|(name, t)| {
            let shape = t.dims().to_vec();
            let data = t
                .to_dtype(candle_core::DType::F32)
                .and_then(|t| t.flatten_all())
                .and_then(|t| t.to_vec1::<f32>())
                .map_err(|e| bad(format!("tensor {name:?}: {e}")))?;
            Ok((name, StateTensor { shape, data }))
        })
        .collect::<Result<_>>()?;
    out.sort_by(|a, b| a.0.cmp(&b.0));
    Ok(out)
}
