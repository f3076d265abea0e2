//! Branch-free `exp`, logistic and `tanh` approximations, and [`FastTanh`], `tanh` as a candle op
//! with its gradient. The LSTM cell and the attention scores use them.

use candle_core::{CpuStorage, CustomOp1, Layout, Shape, Tensor};

use crate::error::Result;

/// `exp(x)` to about 2e-7 relative error, branch-free (so loops over it vectorise): range
/// reduction `x = k ln2 + r`, `|r| ≤ ln2/2`, a degree-6 Taylor polynomial for `e^r`, and `2^k`
/// built from the exponent bits. Inputs are clamped to `[-87, 88]`.
#[inline(always)]
pub fn fast_exp(x: f32) -> f32 {
    const LOG2E: f32 = std::f32::consts::LOG2_E;
    const LN2_HI: f32 = 0.693_145_75;
    const LN2_LO: f32 = 1.428_606_8e-6;
    const ROUND: f32 = 12_582_912.0; // 1.5 · 2^23: adding it rounds to an integer
    let x = x.clamp(-87.0, 88.0);
    let t = x * LOG2E + ROUND;
    let k = t - ROUND;
    let r = (x - k * LN2_HI) - k * LN2_LO;
    let p = 1.0
        + r * (1.0
            + r * (1.0 / 2.0
                + r * (1.0 / 6.0 + r * (1.0 / 24.0 + r * (1.0 / 120.0 + r * (1.0 / 720.0))))));
    // The low mantissa bits of `t` hold k (two's complement offset by 1.5·2^23's bits).
    let bits = t
        .to_bits()
        .wrapping_sub(0x4B40_0000)
        .wrapping_add(127)
        .wrapping_shl(23);
    p * f32::from_bits(bits)
}

/// Logistic function via [`fast_exp`].
#[inline(always)]
pub fn fast_sigmoid(x: f32) -> f32 {
    1.0 / (1.0 + fast_exp(-x))
}

/// `tanh` via [`fast_exp`]: `1 − 2 / (e^{2x} + 1)` (absolute error ~1e-7).
#[inline(always)]
pub fn fast_tanh(x: f32) -> f32 {
    1.0 - 2.0 / (fast_exp(2.0 * x) + 1.0)
}

pub(crate) fn f32_slice<'a>(
    s: &'a CpuStorage,
    l: &Layout,
    op: &str,
) -> candle_core::Result<&'a [f32]> {
    let CpuStorage::F32(v) = s else {
        return Err(candle_core::Error::Msg(format!("{op}: needs f32")));
    };
    let Some((a, b)) = l.contiguous_offsets() else {
        return Err(candle_core::Error::Msg(format!(
            "{op}: needs a contiguous input"
        )));
    };
    Ok(&v[a..b])
}

/// Runs `f` on the values of `t` in row-major order: on its storage where that is contiguous
/// `f32` on the CPU (no copy), else on a copy.
pub(crate) fn with_values<R>(t: &Tensor, f: impl FnOnce(&[f32]) -> R) -> candle_core::Result<R> {
    {
        let (storage, layout) = t.storage_and_layout();
        if let candle_core::Storage::Cpu(CpuStorage::F32(v)) = &*storage {
            if let Some((a, b)) = layout.contiguous_offsets() {
                return Ok(f(&v[a..b]));
            }
        }
    }
    let v = t.flatten_all()?.to_vec1::<f32>()?;
    Ok(f(&v))
}

/// Element-wise [`fast_tanh`] with its gradient `1 − tanh²`.
#[derive(Debug, Clone, Copy)]
pub struct FastTanh;

impl CustomOp1 for FastTanh {
    fn name(&self) -> &'static str {
        "fast-tanh"
    }

    fn cpu_fwd(&self, s: &CpuStorage, l: &Layout) -> candle_core::Result<(CpuStorage, Shape)> {
        let v = f32_slice(s, l, self.name())?;
        let out: Vec<f32> = v.iter().map(|&x| fast_tanh(x)).collect();
        Ok((CpuStorage::F32(out), l.shape().clone()))
    }

    fn bwd(
        &self,
        _arg: &Tensor,
        res: &Tensor,
        grad_res: &Tensor,
    ) -> candle_core::Result<Option<Tensor>> {
        let d = (res.sqr()?.affine(-1.0, 1.0)? * grad_res)?;
        Ok(Some(d))
    }
}

/// [`FastTanh`] applied to a tensor (made contiguous first if needed).
pub fn tanh(x: &Tensor) -> Result<Tensor> {
    Ok(x.contiguous()?.apply_op1(FastTanh)?)
}
