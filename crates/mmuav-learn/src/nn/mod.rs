//! Building blocks written from candle ops, one file per kind of layer:
//!
//! * [`lstm`]: the LSTM recurrence and its fused step, and the [`Lstm`] layer;
//! * [`attention`]: attention pooling over padded sequences, and the [`Attention`] layer;
//! * [`linear`]: affine layers, [`Linear`] and the two-layer [`Mlp`];
//! * [`conv`]: channels-last convolution ([`Conv2d`], on an im2col custom op), 2×2 max pooling
//!   and global average pooling, for the image networks of [`crate::vision`];
//! * [`loss`]: weighted binary cross-entropy and the mean squared error;
//! * [`fast`]: the branch-free `exp`/logistic/`tanh` the LSTM and attention use.
//!
//! A layer is built from a [`crate::params::Params`] under a name prefix, so the same
//! constructor makes fresh trainable weights and reads saved ones.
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

pub mod attention;
pub mod conv;
pub mod fast;
pub mod linear;
pub mod loss;
pub mod lstm;

pub use attention::{attention_pool, Attention, MASKED};
pub use conv::{global_avg_pool, max_pool2, BiasRelu, Conv2d, ConvSpec, Im2Col, MaxPool2};
pub use fast::{fast_exp, fast_sigmoid, fast_tanh, tanh, FastTanh};
pub use linear::{Linear, Mlp};
pub use lstm::{lstm_sequence, Lstm, LstmCell};

use candle_core::{Tensor, D};

use crate::error::Result;

/// Reads a `[B, 1]` or `[B]` tensor as a vector.
pub(crate) fn to_vec_flat(t: &Tensor) -> Result<Vec<f32>> {
    Ok(t.flatten_all()?.to_vec1::<f32>()?)
}

/// Squeezes the last dimension of a `[B, 1]` tensor.
pub(crate) fn squeeze_last(t: &Tensor) -> Result<Tensor> {
    Ok(t.squeeze(D::Minus1)?)
}
