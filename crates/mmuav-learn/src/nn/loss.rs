//! Losses: weighted binary cross-entropy on logits (as a tensor for training, in plain numbers for
//! validation) and the mean squared error.

use candle_core::Tensor;

use crate::error::Result;

/// Weighted binary cross-entropy on logits: `Σ wᵢ·(softplus(zᵢ) − yᵢ zᵢ) / Σ wᵢ`, computed
/// stably as `max(z,0) − y z + ln(1 + e^{−|z|})`. All of `logits`, `targets`, `weights` are `[B]`.
pub(crate) fn weighted_bce_with_logits(
    logits: &Tensor,
    targets: &Tensor,
    weights: &Tensor,
) -> Result<Tensor> {
    let softplus = (logits.relu()? + (logits.abs()?.neg()?.exp()? + 1.0)?.log()?)?;
    let per = (softplus - (logits * targets)?)?;
    let num = (per * weights)?.sum_all()?;
    let den = weights.sum_all()?;
    Ok(num.broadcast_div(&den)?)
}

/// Mean squared error over all elements.
pub(crate) fn mse(pred: &Tensor, target: &Tensor) -> Result<Tensor> {
    Ok((pred - target)?.sqr()?.mean_all()?)
}

/// Logistic function on plain numbers.
pub(crate) fn sigmoid_f32(z: f32) -> f32 {
    1.0 / (1.0 + (-z).exp())
}

/// [`weighted_bce_with_logits`] in plain numbers (f64 sums): UAV samples weigh `pos_weight`,
/// clutter 1. 0 for no samples.
pub(crate) fn bce(logits: &[f32], labels: &[bool], pos_weight: f32) -> f32 {
    let mut num = 0f64;
    let mut den = 0f64;
    for (&z, &y) in logits.iter().zip(labels) {
        let w = if y { f64::from(pos_weight) } else { 1.0 };
        let z = f64::from(z);
        let y = if y { 1.0 } else { 0.0 };
        let l = z.max(0.0) - y * z + (-z.abs()).exp().ln_1p();
        num += w * l;
        den += w;
    }
    if den > 0.0 {
        (num / den) as f32
    } else {
        0.0
    }
}
