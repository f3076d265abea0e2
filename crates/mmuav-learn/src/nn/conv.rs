//! Convolution layers on channels-last (`[N, H, W, C]`, "NHWC") tensors: the [`Conv2d`] layer
//! (any kernel, stride and zero padding), 2×2 max pooling ([`max_pool2`]) and global average
//! pooling ([`global_avg_pool`]). There is no batch normalisation: the networks built on these
//! are three to five layers deep, He-initialised ([`Init::He`]) and trained with AdamW, which
//! needs none.
//!
//! # Why hand-written instead of candle's `conv2d`
//! candle 0.11's CPU `conv2d` works on NCHW through a tiled im2col, and its backward goes through
//! `conv_transpose2d` (a direct loop) plus a convolution of the batch-transposed input with the
//! output gradient as its kernel. Measured on one core (three 3×3 layers of 16/32/64 channels on
//! 32×32 crops, batch 64): forward 77 ms, forward + backward 522 ms, about 1.8 GMAC/s. Here a
//! convolution is an explicit im2col ([`Im2Col`], a custom op: channels-last, so one kernel row
//! of a patch is one contiguous copy; its backward is the matching col2im scatter-add) followed
//! by one gemm matmul with the weight seen as `[kh·kw·C_in, C_out]`, whose backward candle
//! already has (it gives the weight gradient). The ReLU after a convolution is fused with its
//! bias ([`BiasRelu`]). Same network and batch: forward 21–31 ms, forward + backward 116–138 ms
//! on the loaded box (about 4× faster in training); the figures of the networks built on it are
//! in [`crate::vision`].
//!
//! Weights are stored `[kh, kw, C_in, C_out]` ("HWIO"): the reshape to the matmul's
//! `[kh·kw·C_in, C_out]` is free. (ONNX's `Conv` wants `[C_out, C_in, kh, kw]`; the exporter
//! permutes.)

use candle_core::{CpuStorage, CustomOp1, CustomOp2, Layout, Shape, Tensor};

use super::fast::{f32_slice, with_values};
use crate::error::{LearnError, Result};
use crate::params::{Init, Params};

/// Output size of a convolution or pooling window over `size` input pixels, `None` when the
/// window does not fit.
fn out_len(size: usize, kernel: usize, stride: usize, pad: usize) -> Option<usize> {
    let padded = size + 2 * pad;
    if stride == 0 || kernel == 0 || padded < kernel {
        return None;
    }
    Some((padded - kernel) / stride + 1)
}

/// The patches of a convolution: `[N, H, W, C]` in, `[N·Ho·Wo, kh·kw·C]` out, one row per
/// output pixel (row-major over `n, y, x`), columns ordered `(ky, kx, c)`; pixels outside the
/// input (the zero padding) are 0. Backward scatter-adds the patch gradients back (col2im).
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct Im2Col {
    pub kh: usize,
    pub kw: usize,
    pub stride: usize,
    pub pad: usize,
}

/// Where one kernel row of one patch reads: the input offset of its first in-range pixel, the
/// patch column it lands at, and the number of floats.
struct Run {
    src: usize,
    dst: usize,
    len: usize,
}

impl Im2Col {
    /// Output height and width for an `h × w` input.
    pub fn out_size(&self, h: usize, w: usize) -> Option<(usize, usize)> {
        Some((
            out_len(h, self.kh, self.stride, self.pad)?,
            out_len(w, self.kw, self.stride, self.pad)?,
        ))
    }

    fn dims(&self, shape: &Shape) -> candle_core::Result<[usize; 6]> {
        let (n, h, w, c) = shape.dims4()?;
        let (ho, wo) = self.out_size(h, w).ok_or_else(|| {
            candle_core::Error::Msg(format!(
                "im2col: a {}x{} kernel (stride {}, padding {}) does not fit a {h}x{w} input",
                self.kh, self.kw, self.stride, self.pad
            ))
        })?;
        Ok([n, h, w, c, ho, wo])
    }

    /// Calls `f` with the in-range runs of patch row `r`.
    fn runs(&self, d: [usize; 6], r: usize, mut f: impl FnMut(Run)) {
        let [_, h, w, c, ho, wo] = d;
        let (ox, oy, n) = (r % wo, (r / wo) % ho, r / (wo * ho));
        let (pad, kw) = (self.pad as isize, self.kw as isize);
        let x0 = (ox * self.stride) as isize - pad;
        let kx_lo = (-x0).max(0);
        let kx_hi = (w as isize - x0).min(kw);
        if kx_lo >= kx_hi {
            return;
        }
        for ky in 0..self.kh {
            let iy = (oy * self.stride + ky) as isize - pad;
            if iy < 0 || iy >= h as isize {
                continue;
            }
            let row = (n * h + iy as usize) * w;
            f(Run {
                src: (row + (x0 + kx_lo) as usize) * c,
                dst: (ky * self.kw + kx_lo as usize) * c,
                len: (kx_hi - kx_lo) as usize * c,
            });
        }
    }
}

impl CustomOp1 for Im2Col {
    fn name(&self) -> &'static str {
        "im2col-nhwc"
    }

    fn cpu_fwd(&self, s: &CpuStorage, l: &Layout) -> candle_core::Result<(CpuStorage, Shape)> {
        let x = f32_slice(s, l, self.name())?;
        let d = self.dims(l.shape())?;
        let [n, _, _, c, ho, wo] = d;
        let k = self.kh * self.kw * c;
        let mut out = vec![0f32; n * ho * wo * k];
        for (r, row) in out.chunks_exact_mut(k).enumerate() {
            self.runs(d, r, |run| {
                row[run.dst..run.dst + run.len].copy_from_slice(&x[run.src..run.src + run.len]);
            });
        }
        Ok((CpuStorage::F32(out), Shape::from((n * ho * wo, k))))
    }

    fn bwd(
        &self,
        arg: &Tensor,
        _res: &Tensor,
        grad_res: &Tensor,
    ) -> candle_core::Result<Option<Tensor>> {
        let d = self.dims(arg.shape())?;
        let [n, h, w, c, _, _] = d;
        let k = self.kh * self.kw * c;
        let mut dx = vec![0f32; n * h * w * c];
        with_values(grad_res, |g| {
            for (r, row) in g.chunks_exact(k).enumerate() {
                self.runs(d, r, |run| {
                    let dst = &mut dx[run.src..run.src + run.len];
                    for (a, &b) in dst.iter_mut().zip(&row[run.dst..run.dst + run.len]) {
                        *a += b;
                    }
                });
            }
        })?;
        Ok(Some(Tensor::from_vec(dx, (n, h, w, c), arg.device())?))
    }
}

/// 2×2 max pooling with stride 2 of `[N, H, W, C]` (a trailing odd row or column is dropped,
/// as ONNX's `MaxPool` does). Backward sends each output's gradient to the first maximum of its
/// window (in the order top-left, top-right, bottom-left, bottom-right).
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct MaxPool2;

impl MaxPool2 {
    /// Calls `f(o, [a, b, c, d])` for each output pixel, in order: `o` is the offset of its
    /// first channel in the output, `a..d` those of its window's four pixels in the input.
    fn windows(shape: &Shape, mut f: impl FnMut(usize, [usize; 4])) -> candle_core::Result<()> {
        let (n, h, w, c) = shape.dims4()?;
        let (ho, wo) = (h / 2, w / 2);
        let mut o = 0;
        for b in 0..n {
            for oy in 0..ho {
                for ox in 0..wo {
                    let a = ((b * h + 2 * oy) * w + 2 * ox) * c;
                    f(o, [a, a + c, a + w * c, a + w * c + c]);
                    o += c;
                }
            }
        }
        Ok(())
    }

    fn out_shape(shape: &Shape) -> candle_core::Result<Shape> {
        let (n, h, w, c) = shape.dims4()?;
        Ok(Shape::from((n, h / 2, w / 2, c)))
    }
}

impl CustomOp1 for MaxPool2 {
    fn name(&self) -> &'static str {
        "max-pool2-nhwc"
    }

    fn cpu_fwd(&self, s: &CpuStorage, l: &Layout) -> candle_core::Result<(CpuStorage, Shape)> {
        let x = f32_slice(s, l, self.name())?;
        let shape = Self::out_shape(l.shape())?;
        let c = l.shape().dims4()?.3;
        let mut out = vec![0f32; shape.elem_count()];
        Self::windows(l.shape(), |o, [a, b, cc, d]| {
            let win = x[a..a + c]
                .iter()
                .zip(&x[b..b + c])
                .zip(x[cc..cc + c].iter().zip(&x[d..d + c]));
            for (y, ((&p, &q), (&r, &s))) in out[o..o + c].iter_mut().zip(win) {
                *y = p.max(q).max(r.max(s));
            }
        })?;
        Ok((CpuStorage::F32(out), shape))
    }

    fn bwd(
        &self,
        arg: &Tensor,
        _res: &Tensor,
        grad_res: &Tensor,
    ) -> candle_core::Result<Option<Tensor>> {
        let c = arg.dims4()?.3;
        let pass = |x: &[f32], g: &[f32]| {
            let mut dx = vec![0f32; x.len()];
            Self::windows(arg.shape(), |o, win| {
                for ch in 0..c {
                    // The first maximum of the window, in the order top-left .. bottom-right.
                    let mut best = win[0] + ch;
                    for &i in &win[1..] {
                        if x[i + ch] > x[best] {
                            best = i + ch;
                        }
                    }
                    dx[best] += g[o + ch];
                }
            })
            .map(|()| dx)
        };
        // One `?` for each borrowed tensor, one for the pass.
        let dx = with_values(arg, |x| with_values(grad_res, |g| pass(x, g)))???;
        Ok(Some(Tensor::from_vec(dx, arg.shape(), arg.device())?))
    }
}

/// `relu(x + b)` of `x` `[M, C]` and `b` `[C]` in one pass; backward passes the gradient where
/// the output is positive, and sums it over the rows for `b`.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct BiasRelu;

impl CustomOp2 for BiasRelu {
    fn name(&self) -> &'static str {
        "bias-relu"
    }

    fn cpu_fwd(
        &self,
        s1: &CpuStorage,
        l1: &Layout,
        s2: &CpuStorage,
        l2: &Layout,
    ) -> candle_core::Result<(CpuStorage, Shape)> {
        let x = f32_slice(s1, l1, self.name())?;
        let b = f32_slice(s2, l2, self.name())?;
        let (m, c) = l1.shape().dims2()?;
        if b.len() != c {
            return Err(candle_core::Error::Msg(format!(
                "bias-relu: {c} columns but {} biases",
                b.len()
            )));
        }
        let mut out = vec![0f32; m * c];
        for (o, row) in out.chunks_exact_mut(c).zip(x.chunks_exact(c)) {
            for ((y, &v), &bv) in o.iter_mut().zip(row).zip(b) {
                *y = (v + bv).max(0.0);
            }
        }
        Ok((CpuStorage::F32(out), l1.shape().clone()))
    }

    fn bwd(
        &self,
        x: &Tensor,
        b: &Tensor,
        res: &Tensor,
        grad_res: &Tensor,
    ) -> candle_core::Result<(Option<Tensor>, Option<Tensor>)> {
        let (_, c) = x.dims2()?;
        let mut g = grad_res.flatten_all()?.to_vec1::<f32>()?;
        let mut db = vec![0f32; c];
        with_values(res, |r| {
            for (gr, rr) in g.chunks_exact_mut(c).zip(r.chunks_exact(c)) {
                for ((gv, &rv), d) in gr.iter_mut().zip(rr).zip(db.iter_mut()) {
                    if rv <= 0.0 {
                        *gv = 0.0;
                    }
                    *d += *gv;
                }
            }
        })?;
        Ok((
            Some(Tensor::from_vec(g, x.shape(), x.device())?),
            Some(Tensor::from_vec(db, b.shape(), b.device())?),
        ))
    }
}

/// [`MaxPool2`] of `x` `[N, H, W, C]`: `[N, H/2, W/2, C]`.
pub fn max_pool2(x: &Tensor) -> Result<Tensor> {
    let (_, h, w, _) = x.dims4()?;
    if h < 2 || w < 2 {
        return Err(LearnError::Config(format!(
            "2x2 max pooling needs at least 2x2 pixels, got {h}x{w}"
        )));
    }
    Ok(x.contiguous()?.apply_op1(MaxPool2)?)
}

/// Mean over the pixels of `x` `[N, H, W, C]`: `[N, C]`.
pub fn global_avg_pool(x: &Tensor) -> Result<Tensor> {
    let (n, h, w, c) = x.dims4()?;
    Ok(x.reshape((n, h * w, c))?.mean(1)?)
}

/// The geometry of a convolution layer.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct ConvSpec {
    pub c_in: usize,
    pub c_out: usize,
    /// Square kernel side.
    pub kernel: usize,
    pub stride: usize,
    /// Zero padding on every side.
    pub pad: usize,
}

impl ConvSpec {
    /// A `k × k` kernel, stride 1, padded to keep the size (`k` odd).
    pub fn same(c_in: usize, c_out: usize, k: usize) -> Self {
        Self {
            c_in,
            c_out,
            kernel: k,
            stride: 1,
            pad: k / 2,
        }
    }

    fn op(&self) -> Im2Col {
        Im2Col {
            kh: self.kernel,
            kw: self.kernel,
            stride: self.stride,
            pad: self.pad,
        }
    }

    /// Inputs per output value (`kh·kw·C_in`).
    pub fn fan_in(&self) -> usize {
        self.kernel * self.kernel * self.c_in
    }
}

/// A convolution layer's parameters: `prefix.w` `[k, k, C_in, C_out]` and `prefix.b` `[C_out]`.
#[derive(Debug, Clone)]
pub struct Conv2d {
    spec: ConvSpec,
    w: Tensor,
    b: Tensor,
}

impl Conv2d {
    /// A layer followed by a ReLU: He-initialised weight, zero bias.
    pub fn new(p: &mut Params, prefix: &str, spec: ConvSpec) -> Result<Self> {
        Self::with_init(p, prefix, spec, Init::He(spec.fan_in()), Init::Zeros)
    }

    /// A layer with the given initialisations of its weight and bias.
    pub fn with_init(
        p: &mut Params,
        prefix: &str,
        spec: ConvSpec,
        w_init: Init,
        b_init: Init,
    ) -> Result<Self> {
        crate::model::positive_sizes(
            "convolution sizes",
            &[spec.c_in, spec.c_out, spec.kernel, spec.stride],
        )?;
        let k = spec.kernel;
        p.scoped(prefix, |p| {
            Ok(Self {
                spec,
                w: p.get("w", &[k, k, spec.c_in, spec.c_out], w_init)?,
                b: p.get("b", &[spec.c_out], b_init)?,
            })
        })
    }

    pub fn spec(&self) -> ConvSpec {
        self.spec
    }

    /// The weight, `[k, k, C_in, C_out]`.
    pub fn weight(&self) -> &Tensor {
        &self.w
    }

    /// The bias, `[C_out]`.
    pub fn bias(&self) -> &Tensor {
        &self.b
    }

    /// The convolution of `x` `[N, H, W, C_in]`: `[N, Ho, Wo, C_out]`.
    pub fn forward(&self, x: &Tensor) -> Result<Tensor> {
        self.apply(x, false)
    }

    /// `relu` of [`Conv2d::forward`], with the bias and the ReLU fused ([`BiasRelu`]).
    pub fn forward_relu(&self, x: &Tensor) -> Result<Tensor> {
        self.apply(x, true)
    }

    fn apply(&self, x: &Tensor, relu: bool) -> Result<Tensor> {
        let s = self.spec;
        let (n, h, w, c) = x.dims4()?;
        if c != s.c_in {
            return Err(LearnError::Config(format!(
                "convolution expects {} input channels, got {c}",
                s.c_in
            )));
        }
        let op = s.op();
        let (ho, wo) = op.out_size(h, w).ok_or_else(|| {
            LearnError::Config(format!(
                "a {0}x{0} convolution (stride {1}, padding {2}) does not fit a {h}x{w} input",
                s.kernel, s.stride, s.pad
            ))
        })?;
        let cols = if s.kernel == 1 && s.stride == 1 && s.pad == 0 {
            x.reshape((n * h * w, c))?
        } else {
            x.contiguous()?.apply_op1(op)?
        };
        let wm = self.w.reshape((s.fan_in(), s.c_out))?;
        let z = cols.matmul(&wm)?;
        let y = if relu {
            z.apply_op2(&self.b, BiasRelu)?
        } else {
            z.broadcast_add(&self.b)?
        };
        Ok(y.reshape((n, ho, wo, s.c_out))?)
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use candle_core::{Device, Var};
    use rand::SeedableRng;
    use rand_chacha::ChaCha8Rng;

    fn t4(v: Vec<f32>, d: (usize, usize, usize, usize)) -> Tensor {
        Tensor::from_vec(v, d, &Device::Cpu).unwrap()
    }

    fn flat(t: &Tensor) -> Vec<f32> {
        t.flatten_all().unwrap().to_vec1().unwrap()
    }

    /// A layer with the given weight `[k, k, cin, cout]` and bias.
    fn layer(spec: ConvSpec, w: Vec<f32>, b: Vec<f32>) -> Conv2d {
        let k = spec.kernel;
        Conv2d {
            spec,
            w: Tensor::from_vec(w, (k, k, spec.c_in, spec.c_out), &Device::Cpu).unwrap(),
            b: Tensor::from_vec(b, spec.c_out, &Device::Cpu).unwrap(),
        }
    }

    #[test]
    fn conv_sums_windows_by_hand() {
        // 3x3 single-channel image 1..9, a 2x2 kernel of ones, bias 0.5.
        let x = t4((1..=9).map(|v| v as f32).collect(), (1, 3, 3, 1));
        let spec = ConvSpec {
            c_in: 1,
            c_out: 1,
            kernel: 2,
            stride: 1,
            pad: 0,
        };
        let y = layer(spec, vec![1.0; 4], vec![0.5]).forward(&x).unwrap();
        assert_eq!(y.dims(), &[1, 2, 2, 1]);
        // 1+2+4+5, 2+3+5+6, 4+5+7+8, 5+6+8+9 (+0.5)
        assert_eq!(flat(&y), vec![12.5, 16.5, 24.5, 28.5]);
        // Padding 1, stride 2: windows at (-1,-1), (-1,1), (1,-1), (1,1).
        let spec = ConvSpec {
            stride: 2,
            pad: 1,
            ..spec
        };
        let y = layer(spec, vec![1.0; 4], vec![0.0]).forward(&x).unwrap();
        // {1}, {2,3}, {4,7}, {5,6,8,9}
        assert_eq!(flat(&y), vec![1.0, 5.0, 11.0, 28.0]);
    }

    #[test]
    fn conv_mixes_channels_by_hand() {
        // One pixel, two channels (1, 10); a 1x1 kernel to 3 outputs.
        let x = t4(vec![1.0, 10.0], (1, 1, 1, 2));
        // w[0,0,cin,cout]: cin 0 -> (1, 0, 2), cin 1 -> (0, 1, -1)
        let w = vec![1.0, 0.0, 2.0, 0.0, 1.0, -1.0];
        let y = layer(ConvSpec::same(2, 3, 1), w, vec![0.0, 0.0, 1.0])
            .forward(&x)
            .unwrap();
        assert_eq!(flat(&y), vec![1.0, 10.0, 2.0 - 10.0 + 1.0]);
    }

    /// candle's own NCHW `conv2d` as the independent reference, values and gradients.
    #[test]
    fn conv_matches_candle_conv2d_forward_and_backward() {
        let mut rng = ChaCha8Rng::seed_from_u64(4);
        let mut p = Params::fresh(&mut rng);
        for (stride, pad, k) in [(1, 1, 3), (2, 1, 3), (2, 0, 2), (1, 0, 1)] {
            let spec = ConvSpec {
                c_in: 3,
                c_out: 4,
                kernel: k,
                stride,
                pad,
            };
            let conv = Conv2d::new(&mut p, &format!("c{stride}{pad}{k}"), spec).unwrap();
            // (candle's own backward fails on odd sizes with stride 2: even sizes here.)
            let x = Var::randn(0f32, 1.0, (2, 8, 6, 3), &Device::Cpu).unwrap();
            let r = Tensor::randn(0f32, 1.0, conv.forward(&x).unwrap().dims(), &Device::Cpu);
            let r = r.unwrap();
            let ours = conv.forward(&x).unwrap();
            let loss = (&ours * &r).unwrap().sum_all().unwrap();
            let g = loss.backward().unwrap();
            let (gx, gw) = (g.get(&x).unwrap(), g.get(&conv.w).unwrap());

            let xn = x.permute((0, 3, 1, 2)).unwrap();
            let wn = conv.w.permute((3, 2, 0, 1)).unwrap();
            let theirs = xn.conv2d(&wn, pad, stride, 1, 1).unwrap();
            let theirs = theirs.broadcast_add(&conv.b.reshape((1, 4, 1, 1)).unwrap());
            let theirs = theirs.unwrap().permute((0, 2, 3, 1)).unwrap();
            let loss2 = (&theirs * &r).unwrap().sum_all().unwrap();
            let g2 = loss2.backward().unwrap();
            let close = |a: &Tensor, b: &Tensor| {
                let (a, b) = (flat(a), flat(b));
                assert_eq!(a.len(), b.len());
                for (u, v) in a.iter().zip(&b) {
                    assert!(
                        (u - v).abs() < 1e-4,
                        "{u} vs {v} (stride {stride}, pad {pad})"
                    );
                }
            };
            close(&ours, &theirs);
            close(gx, g2.get(&x).unwrap());
            close(gw, g2.get(&conv.w).unwrap());
        }
    }

    /// On an odd-sized input with stride 2, no padding (the last column is read by no
    /// window): the convolution is linear in `x`, so `loss(x + e_i) − loss(x)` is exactly the
    /// gradient of input `i`.
    #[test]
    fn conv_gradient_is_the_difference_quotient_of_the_linear_map() {
        let mut rng = ChaCha8Rng::seed_from_u64(5);
        let mut p = Params::fresh(&mut rng);
        let spec = ConvSpec {
            c_in: 2,
            c_out: 3,
            kernel: 3,
            stride: 2,
            pad: 0,
        };
        let conv = Conv2d::new(&mut p, "c", spec).unwrap();
        let dims = (2, 7, 6, 2);
        let x0: Vec<f32> = (0..2 * 7 * 6 * 2)
            .map(|i| ((i * 37) % 11) as f32 / 11.0)
            .collect();
        let x = Var::from_tensor(&t4(x0.clone(), dims)).unwrap();
        let y = conv.forward(&x).unwrap();
        // Rows 0..=2, 2..=4, 4..=6; columns 0..=2, 2..=4.
        assert_eq!(y.dims(), &[2, 3, 2, 3]);
        let r = Tensor::randn(0f32, 1.0, y.dims(), &Device::Cpu).unwrap();
        let loss = |x: &Tensor| -> f64 {
            let v = (conv.forward(x).unwrap() * &r).unwrap().sum_all().unwrap();
            f64::from(v.to_scalar::<f32>().unwrap())
        };
        let total = (y * &r).unwrap().sum_all().unwrap();
        let g = flat(total.backward().unwrap().get(&x).unwrap());
        let base = loss(&t4(x0.clone(), dims));
        // Offsets ((n·7 + y)·6 + x)·2 + c; 10 and 167 are in column 5.
        for i in [0, 5, 10, 13, 60, 83, 166, 167] {
            let mut xi = x0.clone();
            xi[i] += 1.0;
            let d = loss(&t4(xi, dims)) - base;
            assert!(
                (d - f64::from(g[i])).abs() < 1e-3,
                "input {i}: {d} vs {}",
                g[i]
            );
        }
        let col5 = |i: usize| (i / 2) % 6 == 5;
        assert!((0..g.len()).filter(|&i| col5(i)).all(|i| g[i] == 0.0));
        assert!((0..g.len()).filter(|&i| !col5(i)).all(|i| g[i] != 0.0));
    }

    #[test]
    fn max_pool_takes_window_maxima_and_routes_gradients_to_them() {
        // 4x5 single channel: the last column is dropped.
        #[rustfmt::skip]
        let v = vec![
            1.0, 2.0, 0.0, 0.0, 9.0,
            3.0, 4.0, 0.0, 7.0, 9.0,
            5.0, 5.0, -1.0, -2.0, 9.0,
            5.0, 5.0, -3.0, -4.0, 9.0,
        ];
        let x = Var::from_tensor(&t4(v, (1, 4, 5, 1))).unwrap();
        let y = max_pool2(&x).unwrap();
        assert_eq!(y.dims(), &[1, 2, 2, 1]);
        assert_eq!(flat(&y), vec![4.0, 7.0, 5.0, -1.0]);
        let r = Tensor::new(&[1f32, 2.0, 3.0, 4.0], &Device::Cpu).unwrap();
        let loss = (y.flatten_all().unwrap() * r).unwrap().sum_all().unwrap();
        let g = flat(loss.backward().unwrap().get(&x).unwrap());
        let mut want = vec![0f32; 20];
        want[6] = 1.0; // the 4
        want[8] = 2.0; // the 7
        want[10] = 3.0; // the first of the tied 5s
        want[12] = 4.0; // the -1
        assert_eq!(g, want);
    }

    #[test]
    fn bias_relu_by_hand() {
        // Rows (1, -2) and (-1, 0.5), bias (0.5, 1): relu -> (1.5, 0), (0, 1.5).
        let x = Var::from_tensor(&Tensor::new(&[[1f32, -2.0], [-1.0, 0.5]], &Device::Cpu).unwrap())
            .unwrap();
        let b = Var::from_tensor(&Tensor::new(&[0.5f32, 1.0], &Device::Cpu).unwrap()).unwrap();
        let y = x.apply_op2(&b, BiasRelu).unwrap();
        assert_eq!(
            y.to_vec2::<f32>().unwrap(),
            vec![vec![1.5, 0.0], vec![0.0, 1.5]]
        );
        // d/dx of Σ y·r passes r where y > 0; d/db sums it over rows.
        let r = Tensor::new(&[[1f32, 2.0], [3.0, 4.0]], &Device::Cpu).unwrap();
        let g = (y * r).unwrap().sum_all().unwrap().backward().unwrap();
        let gx = g.get(&x).unwrap().to_vec2::<f32>().unwrap();
        assert_eq!(gx, vec![vec![1.0, 0.0], vec![0.0, 4.0]]);
        assert_eq!(g.get(&b).unwrap().to_vec1::<f32>().unwrap(), vec![1.0, 4.0]);
    }

    #[test]
    fn global_average_pool_by_hand() {
        // 1x2x2x2: channel 0 = 1,2,3,4, channel 1 = 10,20,30,40.
        let x = t4(
            vec![1.0, 10.0, 2.0, 20.0, 3.0, 30.0, 4.0, 40.0],
            (1, 2, 2, 2),
        );
        assert_eq!(flat(&global_avg_pool(&x).unwrap()), vec![2.5, 25.0]);
    }

    #[test]
    fn a_kernel_larger_than_the_input_is_an_error() {
        let x = t4(vec![0.0; 4], (1, 2, 2, 1));
        let spec = ConvSpec {
            c_in: 1,
            c_out: 1,
            kernel: 3,
            stride: 1,
            pad: 0,
        };
        let e = layer(spec, vec![0.0; 9], vec![0.0])
            .forward(&x)
            .unwrap_err();
        assert!(e.to_string().contains("does not fit a 2x2 input"), "{e}");
        let e = layer(ConvSpec::same(2, 1, 1), vec![0.0; 2], vec![0.0])
            .forward(&x)
            .unwrap_err();
        assert!(e.to_string().contains("2 input channels"), "{e}");
    }
}
