//! The LSTM recurrence over a padded, time-major batch ([`lstm_sequence`]), its fused step
//! ([`LstmCell`]), and the [`Lstm`] layer that holds its named parameters.

use candle_core::{CpuStorage, CustomOp2, DType, Layout, Shape, Tensor};

use super::fast::{f32_slice, fast_sigmoid, fast_tanh};
use crate::error::Result;
use crate::params::{Init, Params};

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

/// An LSTM layer's parameters: `w_ih` `[F, 4H]`, `w_hh` `[H, 4H]`, `b` `[4H]` (gate order
/// `[i, f, o, g]`, forget-gate bias 1 at initialisation).
#[derive(Debug, Clone)]
pub struct Lstm {
    w_ih: Tensor,
    w_hh: Tensor,
    b: Tensor,
}

impl Lstm {
    /// `prefix.w_ih`, `prefix.w_hh`, `prefix.b` for `input` features and `hidden` units.
    pub fn new(p: &mut Params, prefix: &str, input: usize, hidden: usize) -> Result<Self> {
        p.scoped(prefix, |p| {
            Ok(Self {
                w_ih: p.get("w_ih", &[input, 4 * hidden], Init::FanIn(hidden))?,
                w_hh: p.get("w_hh", &[hidden, 4 * hidden], Init::FanIn(hidden))?,
                b: p.get("b", &[4 * hidden], Init::LstmBias(hidden))?,
            })
        })
    }

    /// [`lstm_sequence`] of `x` `[T, B, F]`: the hidden states `[T, B, H]`.
    pub fn forward(&self, x: &Tensor) -> Result<Tensor> {
        lstm_sequence(x, &self.w_ih, &self.w_hh, &self.b)
    }
}
