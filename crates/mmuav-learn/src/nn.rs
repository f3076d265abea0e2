//! Building blocks written from candle ops: the LSTM recurrence, attention pooling, weighted
//! binary cross-entropy, and the training progress types shared by the trainers.
//!
//! # Why a hand-written LSTM
//! `candle_nn::LSTM` works, but its `step` multiplies the input by `W_ih` again at every time
//! step and it has no notion of a padding mask. [`lstm_sequence`] projects the inputs of all
//! steps with one `[T·B, F] × [F, 4H]` matmul, skips the recurrent matmul at the first step
//! (the state is zero there), keeps the weights pre-transposed (`[in, 4H]`, no strided
//! transposes in the hot loop) and does all gate arithmetic of a step in one fused custom op
//! ([`LstmCell`], with a hand-written backward) using branch-free exp/tanh approximations
//! ([`fast_exp`]). Measured forward passes (T=20, B=300, one thread, on a loaded 2-core box,
//! `bench` example): hidden 32: 5.8 ms vs candle-nn's 19.8 ms; hidden 64: 9.5 ms vs 39.5 ms.
//! candle-nn's cell issues ~15 tensor ops per step with libm sigmoid/tanh and strided chunks. With the
//! padding at the end of each sequence a forward LSTM needs no state freezing: the hidden states
//! of real steps never see the padding, and attention pooling masks the padded ones out.

use candle_core::{CpuStorage, CustomOp1, CustomOp2, DType, Layout, Shape, Tensor, D};

use crate::error::Result;

/// Runs an LSTM over a time-major batch.
///
/// * `x`: `[T, B, F]` inputs;
/// * `w_ih`: `[F, 4H]`, `w_hh`: `[H, 4H]`, `b`: `[4H]`, gate order `[i, f, o, g]`.
///
/// Returns the hidden states `[T, B, H]` of every step, from a zero initial state:
/// `i,f,o = σ(·)`, `g = tanh(·)` of `x_t W_ih + h_{t-1} W_hh + b`; `c_t = f⊙c_{t-1} + i⊙g`;
/// `h_t = o⊙tanh(c_t)`. The gate arithmetic of a step is one fused op ([`LstmCell`]).
pub fn lstm_sequence(x: &Tensor, w_ih: &Tensor, w_hh: &Tensor, b: &Tensor) -> Result<Tensor> {
    let (t_len, batch, feat) = x.dims3()?;
    let hidden = w_hh.dim(0)?;
    let xp = x
        .reshape((t_len * batch, feat))?
        .matmul(w_ih)?
        .broadcast_add(b)?
        .reshape((t_len, batch, 4 * hidden))?;
    let mut hs = Vec::with_capacity(t_len);
    let mut state = Tensor::zeros((batch, 2 * hidden), DType::F32, x.device())?;
    for t in 0..t_len {
        let xt = xp.get(t)?;
        let gates = if t == 0 {
            xt
        } else {
            (xt + state.narrow(1, 0, hidden)?.matmul(w_hh)?)?
        };
        state = gates.apply_op2(&state, LstmCell { hidden })?;
        hs.push(state.narrow(1, 0, hidden)?);
    }
    Ok(Tensor::stack(&hs, 0)?)
}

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

fn f32_slice<'a>(s: &'a CpuStorage, l: &Layout, op: &str) -> candle_core::Result<&'a [f32]> {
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

/// One LSTM step's gate arithmetic as a single op.
///
/// Inputs: pre-activations `[B, 4H]` (gate order `[i, f, o, g]`) and the previous state
/// `[B, 2H]` = `[h | c]` (only `c` is read). Output: the new state `[B, 2H]` = `[h | c]`.
/// Backward recomputes the gates from the saved inputs.
#[derive(Debug, Clone, Copy)]
pub struct LstmCell {
    pub hidden: usize,
}

impl CustomOp2 for LstmCell {
    fn name(&self) -> &'static str {
        "lstm-cell"
    }

    fn cpu_fwd(
        &self,
        s1: &CpuStorage,
        l1: &Layout,
        s2: &CpuStorage,
        l2: &Layout,
    ) -> candle_core::Result<(CpuStorage, Shape)> {
        let h = self.hidden;
        let gates = f32_slice(s1, l1, self.name())?;
        let prev = f32_slice(s2, l2, self.name())?;
        let (b, w) = l1.shape().dims2()?;
        if w != 4 * h || l2.shape().dims2()? != (b, 2 * h) {
            return Err(candle_core::Error::Msg(format!(
                "lstm-cell: shapes {:?} / {:?} for hidden {h}",
                l1.shape(),
                l2.shape()
            )));
        }
        let mut out = vec![0f32; b * 2 * h];
        let mut act = vec![0f32; 4 * h];
        for ((g, p), o) in gates
            .chunks_exact(4 * h)
            .zip(prev.chunks_exact(2 * h))
            .zip(out.chunks_exact_mut(2 * h))
        {
            // Separate passes over contiguous slices so that each loop vectorises.
            let (sig, tg) = act.split_at_mut(3 * h);
            for (a, &x) in sig.iter_mut().zip(&g[..3 * h]) {
                *a = fast_sigmoid(x);
            }
            for (a, &x) in tg.iter_mut().zip(&g[3 * h..]) {
                *a = fast_tanh(x);
            }
            let (i, rest) = sig.split_at(h);
            let (f, og) = rest.split_at(h);
            let (oh, oc) = o.split_at_mut(h);
            for ((((c, &i), &f), &gv), &cp) in oc.iter_mut().zip(i).zip(f).zip(&*tg).zip(&p[h..]) {
                *c = f * cp + i * gv;
            }
            for ((hv, &c), &o) in oh.iter_mut().zip(&*oc).zip(og) {
                *hv = o * fast_tanh(c);
            }
        }
        Ok((CpuStorage::F32(out), Shape::from((b, 2 * h))))
    }

    fn bwd(
        &self,
        gates: &Tensor,
        prev: &Tensor,
        res: &Tensor,
        grad_res: &Tensor,
    ) -> candle_core::Result<(Option<Tensor>, Option<Tensor>)> {
        let h = self.hidden;
        let (b, _) = gates.dims2()?;
        let g = gates.flatten_all()?.to_vec1::<f32>()?;
        let p = prev.flatten_all()?.to_vec1::<f32>()?;
        let r = res.flatten_all()?.to_vec1::<f32>()?;
        let d = grad_res.flatten_all()?.to_vec1::<f32>()?;
        let mut dg = vec![0f32; b * 4 * h];
        let mut dp = vec![0f32; b * 2 * h];
        for n in 0..b {
            let g = &g[n * 4 * h..(n + 1) * 4 * h];
            let c_prev = &p[n * 2 * h + h..(n + 1) * 2 * h];
            let c = &r[n * 2 * h + h..(n + 1) * 2 * h];
            let dh = &d[n * 2 * h..n * 2 * h + h];
            let dc_in = &d[n * 2 * h + h..(n + 1) * 2 * h];
            let dgn = &mut dg[n * 4 * h..(n + 1) * 4 * h];
            let dpn = &mut dp[n * 2 * h + h..(n + 1) * 2 * h];
            for u in 0..h {
                let i = fast_sigmoid(g[u]);
                let f = fast_sigmoid(g[h + u]);
                let o = fast_sigmoid(g[2 * h + u]);
                let gv = fast_tanh(g[3 * h + u]);
                let tc = fast_tanh(c[u]);
                let dc = dc_in[u] + dh[u] * o * (1.0 - tc * tc);
                dgn[u] = dc * gv * i * (1.0 - i);
                dgn[h + u] = dc * c_prev[u] * f * (1.0 - f);
                dgn[2 * h + u] = dh[u] * tc * o * (1.0 - o);
                dgn[3 * h + u] = dc * i * (1.0 - gv * gv);
                dpn[u] = dc * f;
            }
        }
        let dev = gates.device();
        Ok((
            Some(Tensor::from_vec(dg, (b, 4 * h), dev)?),
            Some(Tensor::from_vec(dp, (b, 2 * h), dev)?),
        ))
    }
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

/// `x W + b` for `x: [N, in]`, `w: [in, out]`, `b: [out]`.
pub(crate) fn linear(x: &Tensor, w: &Tensor, b: &Tensor) -> Result<Tensor> {
    Ok(x.matmul(w)?.broadcast_add(b)?)
}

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

/// Reads a `[B, 1]` or `[B]` tensor as a vector.
pub(crate) fn to_vec_flat(t: &Tensor) -> Result<Vec<f32>> {
    Ok(t.flatten_all()?.to_vec1::<f32>()?)
}

/// Squeezes the last dimension of a `[B, 1]` tensor.
pub(crate) fn squeeze_last(t: &Tensor) -> Result<Tensor> {
    Ok(t.squeeze(D::Minus1)?)
}

/// Binary classification metrics at a threshold.
#[derive(Debug, Clone, Copy, PartialEq, serde::Serialize, serde::Deserialize)]
pub struct ClassMetrics {
    /// tp / (tp + fp); 0 when nothing is predicted positive.
    pub precision: f32,
    /// tp / (tp + fn); 0 when there are no positives.
    pub recall: f32,
    /// (tp + tn) / n.
    pub accuracy: f32,
    pub tp: usize,
    pub fp: usize,
    pub tn: usize,
    pub fn_: usize,
}

impl ClassMetrics {
    /// Metrics of probabilities `probs` against boolean labels at `threshold`.
    pub fn compute(probs: &[f32], labels: &[bool], threshold: f32) -> Self {
        let (mut tp, mut fp, mut tn, mut fn_) = (0, 0, 0, 0);
        for (p, &l) in probs.iter().zip(labels) {
            match (*p >= threshold, l) {
                (true, true) => tp += 1,
                (true, false) => fp += 1,
                (false, false) => tn += 1,
                (false, true) => fn_ += 1,
            }
        }
        let ratio = |a: usize, b: usize| if b == 0 { 0.0 } else { a as f32 / b as f32 };
        Self {
            precision: ratio(tp, tp + fp),
            recall: ratio(tp, tp + fn_),
            accuracy: ratio(tp + tn, tp + fp + tn + fn_),
            tp,
            fp,
            tn,
            fn_,
        }
    }
}

/// What a trainer reports at the end of an epoch.
#[derive(Debug, Clone, PartialEq)]
pub struct EpochReport {
    /// 1-based epoch number.
    pub epoch: usize,
    /// Maximum number of epochs.
    pub epochs: usize,
    /// Mean training loss over the epoch's mini-batches.
    pub train_loss: f32,
    /// Loss on the validation split (none without one).
    pub val_loss: Option<f32>,
    /// Classifier only: validation precision/recall/accuracy.
    pub val_metrics: Option<ClassMetrics>,
    /// Centre regressor only: validation RMS centre error, metres.
    pub val_rmse: Option<f32>,
    /// Whether this epoch is the best so far (its weights are kept).
    pub best: bool,
}

/// Training progress, for a progress bar; the library itself never prints.
#[derive(Debug, Clone, PartialEq)]
pub enum TrainEvent {
    /// Training starts: sizes of the splits and the number of batches per epoch.
    Start {
        n_train: usize,
        n_val: usize,
        batches_per_epoch: usize,
        epochs: usize,
    },
    /// One mini-batch done.
    Batch {
        epoch: usize,
        batch: usize,
        batches: usize,
        loss: f32,
    },
    /// One epoch done.
    Epoch(EpochReport),
    /// Validation loss stopped improving; the best epoch's weights are restored.
    EarlyStop { epoch: usize, best_epoch: usize },
}

/// Copies of the current values of a set of variables (to restore the best epoch later).
pub(crate) fn snapshot(vars: &[candle_core::Var]) -> Result<Vec<Tensor>> {
    vars.iter()
        .map(|v| Ok(v.as_tensor().detach().copy()?))
        .collect()
}

/// Sets variables back to a snapshot.
pub(crate) fn restore(vars: &[candle_core::Var], snap: &[Tensor]) -> Result<()> {
    for (v, s) in vars.iter().zip(snap) {
        v.set(s)?;
    }
    Ok(())
}
