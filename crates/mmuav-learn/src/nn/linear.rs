//! Affine layers: `linear`, the [`Linear`] layer and the two-layer [`Mlp`] head.

use candle_core::Tensor;

use crate::error::Result;
use crate::params::{Init, Params};

/// `x W + b` for `x: [N, in]`, `w: [in, out]`, `b: [out]`.
pub(crate) fn linear(x: &Tensor, w: &Tensor, b: &Tensor) -> Result<Tensor> {
    Ok(x.matmul(w)?.broadcast_add(b)?)
}

/// An affine layer's parameters: weight `[in, out]` (uniform ±1/sqrt(in) at initialisation)
/// and bias `[out]` (zeros).
#[derive(Debug, Clone)]
pub struct Linear {
    w: Tensor,
    b: Tensor,
}

impl Linear {
    /// The weight `w_name` and bias `b_name` (under the current prefix).
    pub fn new(
        p: &mut Params,
        w_name: &str,
        b_name: &str,
        input: usize,
        output: usize,
    ) -> Result<Self> {
        Ok(Self {
            w: p.get(w_name, &[input, output], Init::FanIn(input))?,
            b: p.get(b_name, &[output], Init::Zeros)?,
        })
    }

    /// `x W + b` for `x: [N, in]`.
    pub fn forward(&self, x: &Tensor) -> Result<Tensor> {
        linear(x, &self.w, &self.b)
    }

    /// The weight `[in, out]` and the bias `[out]`.
    pub fn params(&self) -> (&Tensor, &Tensor) {
        (&self.w, &self.b)
    }
}

/// Two affine layers with a ReLU between: `prefix.w1`, `prefix.b1`, `prefix.w2`, `prefix.b2`.
#[derive(Debug, Clone)]
pub struct Mlp {
    first: Linear,
    second: Linear,
}

impl Mlp {
    pub fn new(
        p: &mut Params,
        prefix: &str,
        input: usize,
        hidden: usize,
        output: usize,
    ) -> Result<Self> {
        p.scoped(prefix, |p| {
            Ok(Self {
                first: Linear::new(p, "w1", "b1", input, hidden)?,
                second: Linear::new(p, "w2", "b2", hidden, output)?,
            })
        })
    }

    /// `relu(x W1 + b1) W2 + b2` for `x: [N, in]`.
    pub fn forward(&self, x: &Tensor) -> Result<Tensor> {
        self.second.forward(&self.first.forward(x)?.relu()?)
    }
}
