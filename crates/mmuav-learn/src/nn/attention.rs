//! Attention pooling over the hidden states of a padded batch ([`attention_pool`]) and the
//! [`Attention`] layer that holds its named parameters.

use candle_core::Tensor;

use super::fast::FastTanh;
use crate::error::Result;
use crate::params::{Init, Params};

/// Attention pooling over all hidden states.
///
/// `hs`: `[T, B, H]`; `mask_add`: `[T, B, 1]`, 0 for real steps and a large negative number
/// (see [`MASKED`]) for padding; `w`: `[H, A]`, `b`: `[A]`, `v`: `[A, 1]`.
/// Scores `s_t = vᵀ tanh(W h_t + b)`, weights `α = softmax_t(s + mask)` (padded steps get
/// exactly 0), result `Σ_t α_t h_t`. Returns `(pooled [B, H], weights [T, B, 1])`.
pub fn attention_pool(
    hs: &Tensor,
    mask_add: &Tensor,
    w: &Tensor,
    b: &Tensor,
    v: &Tensor,
) -> Result<(Tensor, Tensor)> {
    let (t_len, batch, hidden) = hs.dims3()?;
    let scores = hs
        .reshape((t_len * batch, hidden))?
        .matmul(w)?
        .broadcast_add(b)?
        .apply_op1(FastTanh)?
        .matmul(v)?
        .reshape((t_len, batch, 1))?;
    let weights = candle_nn::ops::softmax(&(scores + mask_add)?, 0)?;
    let pooled = hs.broadcast_mul(&weights)?.sum(0)?;
    Ok((pooled, weights))
}

/// The additive mask value of padded steps: `exp` of it underflows to exactly 0.
pub const MASKED: f32 = -1e9;

/// An attention-pooling layer's parameters: `w` `[H, A]`, `b` `[A]`, `v` `[A, 1]`.
#[derive(Debug, Clone)]
pub struct Attention {
    w: Tensor,
    b: Tensor,
    v: Tensor,
}

impl Attention {
    /// `prefix.w`, `prefix.b`, `prefix.v` for `hidden` inputs and projection size `size`.
    pub fn new(p: &mut Params, prefix: &str, hidden: usize, size: usize) -> Result<Self> {
        p.scoped(prefix, |p| {
            Ok(Self {
                w: p.get("w", &[hidden, size], Init::FanIn(hidden))?,
                b: p.get("b", &[size], Init::Zeros)?,
                v: p.get("v", &[size, 1], Init::FanIn(size))?,
            })
        })
    }

    /// [`attention_pool`] of `hs` under `mask_add`: `(pooled [B, H], weights [T, B, 1])`.
    pub fn forward(&self, hs: &Tensor, mask_add: &Tensor) -> Result<(Tensor, Tensor)> {
        attention_pool(hs, mask_add, &self.w, &self.b, &self.v)
    }
}
