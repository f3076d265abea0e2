//! Named parameters, in the manner of candle-nn's `VarBuilder`/`VarMap`: a layer asks its
//! [`Params`] for `"prefix.name"` of a shape with an [`Init`], and gets either a fresh trainable
//! variable drawn from the training run's seeded RNG or the tensor of that name from a weights
//! file (checked against the shape). Every network is built by one function from either source,
//! so training and loading cannot disagree about names or shapes.
//!
//! Fresh parameters are drawn in the order the layers ask for them, from the `ChaCha8Rng` of
//! the training run (never candle's thread RNG): the same seed gives the same weights.

use std::collections::HashMap;
use std::path::{Path, PathBuf};

use candle_core::{DType, Device, Tensor, Var};
use rand::Rng;
use rand_chacha::ChaCha8Rng;

use crate::error::{LearnError, Result};
use crate::store::{save_tensors, Blob};

/// How a parameter is initialised when training starts.
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum Init {
    /// Uniform in ±1/sqrt(fan_in).
    FanIn(usize),
    /// He (Kaiming) uniform for layers followed by a ReLU: uniform in ±sqrt(6/fan_in), so that
    /// activations keep their scale through a stack of layers.
    He(usize),
    /// Every element `v` (e.g. a detector's heat-map bias at the logit of a small prior).
    Const(f32),
    /// All zeros.
    Zeros,
    /// LSTM gate bias, gate order `[i, f, o, g]`: 1 for the forget gate, 0 elsewhere.
    LstmBias(usize),
}

enum Source<'a> {
    /// Fresh variables from a seeded RNG.
    Fresh {
        rng: &'a mut ChaCha8Rng,
        vars: Vec<Var>,
    },
    /// Tensors by name; `origin` names them in errors.
    Stored {
        tensors: &'a HashMap<String, Tensor>,
        origin: &'a Path,
    },
}

/// The parameter store a network is built from (see the module docs).
pub struct Params<'a> {
    source: Source<'a>,
    prefix: Vec<String>,
    taken: Vec<(String, Tensor)>,
}

impl<'a> Params<'a> {
    /// Fresh trainable parameters drawn from `rng`.
    pub(crate) fn fresh(rng: &'a mut ChaCha8Rng) -> Self {
        Self::new(Source::Fresh {
            rng,
            vars: Vec::new(),
        })
    }

    /// The parameters of `weights`.
    pub(crate) fn stored(weights: &'a Weights) -> Self {
        Self::new(Source::Stored {
            tensors: &weights.tensors,
            origin: &weights.origin,
        })
    }

    fn new(source: Source<'a>) -> Self {
        Self {
            source,
            prefix: Vec::new(),
            taken: Vec::new(),
        }
    }

    /// Runs `build` with `prefix.` put before every name it asks for (nests).
    pub fn scoped<T>(
        &mut self,
        prefix: &str,
        build: impl FnOnce(&mut Self) -> Result<T>,
    ) -> Result<T> {
        self.prefix.push(prefix.to_string());
        let out = build(self);
        self.prefix.pop();
        out
    }

    /// The parameter `name` (under the current prefix) of shape `shape`.
    pub fn get(&mut self, name: &str, shape: &[usize], init: Init) -> Result<Tensor> {
        let mut full = String::new();
        for p in &self.prefix {
            full.push_str(p);
            full.push('.');
        }
        full.push_str(name);
        let t = match &mut self.source {
            Source::Fresh { rng, vars } => {
                let t = Tensor::from_vec(draw(rng, shape, init), shape, &Device::Cpu)?;
                let var = Var::from_tensor(&t)?;
                let out = var.as_tensor().clone();
                vars.push(var);
                out
            }
            Source::Stored { tensors, origin } => stored(tensors, origin, &full, shape)?,
        };
        self.taken.push((full, t.clone()));
        Ok(t)
    }

    /// The trainable variables handed out, in order (empty for stored parameters).
    pub(crate) fn into_trainable(self) -> Trainable {
        let vars = match self.source {
            Source::Fresh { vars, .. } => vars,
            Source::Stored { .. } => Vec::new(),
        };
        let names = self.taken.into_iter().map(|(n, _)| n).collect();
        Trainable { names, vars }
    }

    /// The named tensors handed out, as the weights of a built network.
    pub(crate) fn into_weights(self, origin: &Path) -> Weights {
        Weights {
            origin: origin.to_path_buf(),
            tensors: self.taken.iter().cloned().collect(),
            order: self.taken.into_iter().map(|(n, _)| n).collect(),
        }
    }
}

fn draw(rng: &mut ChaCha8Rng, shape: &[usize], init: Init) -> Vec<f32> {
    let n: usize = shape.iter().product();
    match init {
        Init::FanIn(fan_in) => {
            let a = 1.0 / (fan_in.max(1) as f32).sqrt();
            (0..n).map(|_| rng.random_range(-a..=a)).collect()
        }
        Init::He(fan_in) => {
            let a = (6.0 / fan_in.max(1) as f32).sqrt();
            (0..n).map(|_| rng.random_range(-a..=a)).collect()
        }
        Init::Zeros => vec![0.0; n],
        Init::Const(v) => vec![v; n],
        Init::LstmBias(h) => (0..n)
            .map(|i| if (h..2 * h).contains(&i) { 1.0 } else { 0.0 })
            .collect(),
    }
}

fn stored(
    tensors: &HashMap<String, Tensor>,
    origin: &Path,
    name: &str,
    shape: &[usize],
) -> Result<Tensor> {
    let t = tensors.get(name).ok_or_else(|| LearnError::MissingTensor {
        path: origin.to_path_buf(),
        name: name.to_string(),
    })?;
    if t.dims() != shape || t.dtype() != DType::F32 {
        return Err(LearnError::BadTensor {
            path: origin.to_path_buf(),
            name: name.to_string(),
            found: t.dims().to_vec(),
            expected: shape.to_vec(),
        });
    }
    Ok(t.clone())
}

/// A network's trainable variables with their names.
pub(crate) struct Trainable {
    names: Vec<String>,
    vars: Vec<Var>,
}

impl Trainable {
    pub fn vars(&self) -> &[Var] {
        &self.vars
    }

    /// Copies of the current values (to restore the best epoch later).
    pub fn snapshot(&self) -> Result<Vec<Tensor>> {
        self.vars
            .iter()
            .map(|v| Ok(v.as_tensor().detach().copy()?))
            .collect()
    }

    /// Sets the variables back to a snapshot.
    pub fn restore(&self, snap: &[Tensor]) -> Result<()> {
        for (v, s) in self.vars.iter().zip(snap) {
            v.set(s)?;
        }
        Ok(())
    }

    /// The current values as weights (detached: no gradient tracking, storage shared).
    pub fn weights(&self) -> Weights {
        let pairs: Vec<(String, Tensor)> = self
            .names
            .iter()
            .zip(&self.vars)
            .map(|(n, v)| (n.clone(), v.as_tensor().detach()))
            .collect();
        Weights {
            origin: PathBuf::from("<training>"),
            order: self.names.clone(),
            tensors: pairs.into_iter().collect(),
        }
    }
}

/// Named tensors: the weights of a network, or the contents of a weights file.
#[derive(Debug, Clone)]
pub struct Weights {
    origin: PathBuf,
    tensors: HashMap<String, Tensor>,
    /// Names in the order the network asked for them (all of a file's, sorted, when read).
    order: Vec<String>,
}

impl Weights {
    /// Reads a safetensors blob; errors name its file.
    pub(crate) fn from_blob(blob: &Blob) -> Result<Self> {
        let tensors =
            candle_core::safetensors::load_buffer(&blob.bytes, &Device::Cpu).map_err(|e| {
                LearnError::Safetensors {
                    path: blob.path.clone(),
                    msg: e.to_string(),
                }
            })?;
        let mut order: Vec<String> = tensors.keys().cloned().collect();
        order.sort_unstable();
        Ok(Self {
            origin: blob.path.clone(),
            tensors,
            order,
        })
    }

    /// Saves as a safetensors file, atomically.
    pub(crate) fn save(&self, path: &Path) -> Result<()> {
        let named: Vec<(&str, &Tensor)> = self
            .order
            .iter()
            .filter_map(|n| self.tensors.get(n).map(|t| (n.as_str(), t)))
            .collect();
        save_tensors(path, &named)
    }

    /// The names, in order.
    pub fn names(&self) -> &[String] {
        &self.order
    }

    /// The tensor called `name`.
    pub fn get(&self, name: &str) -> Option<&Tensor> {
        self.tensors.get(name)
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use rand::SeedableRng;

    fn build(p: &mut Params) -> Result<(Tensor, Tensor, Tensor)> {
        let a = p.scoped("layer", |p| p.get("w", &[2, 3], Init::FanIn(2)))?;
        let b = p.get("b", &[4], Init::LstmBias(1))?;
        let c = p.scoped("x", |p| p.scoped("y", |p| p.get("z", &[1], Init::Zeros)))?;
        Ok((a, b, c))
    }

    #[test]
    fn fresh_draws_in_order_and_stored_reads_back_by_name() {
        let mut rng = ChaCha8Rng::seed_from_u64(1);
        let mut p = Params::fresh(&mut rng);
        let (a, b, _) = build(&mut p).unwrap();
        let t = p.into_trainable();
        assert_eq!(t.names, vec!["layer.w", "b", "x.y.z"]);
        assert_eq!(t.vars().len(), 3);
        // Same draws as a plain loop over the RNG, bounds ±1/sqrt(2).
        let mut rng2 = ChaCha8Rng::seed_from_u64(1);
        let want: Vec<f32> = (0..6)
            .map(|_| rng2.random_range(-(0.5f32.sqrt())..=0.5f32.sqrt()))
            .collect();
        assert_eq!(a.flatten_all().unwrap().to_vec1::<f32>().unwrap(), want);
        assert_eq!(b.to_vec1::<f32>().unwrap(), vec![0.0, 1.0, 0.0, 0.0]);

        let w = t.weights();
        let mut q = Params::stored(&w);
        let (a2, _, _) = build(&mut q).unwrap();
        assert_eq!(a2.flatten_all().unwrap().to_vec1::<f32>().unwrap(), want);
        assert_eq!(q.into_weights(Path::new("x")).names(), w.names());
    }

    #[test]
    fn stored_checks_names_and_shapes() {
        let mut rng = ChaCha8Rng::seed_from_u64(1);
        let mut p = Params::fresh(&mut rng);
        p.get("w", &[2, 3], Init::Zeros).unwrap();
        let w = p.into_trainable().weights();
        let e = Params::stored(&w)
            .get("v", &[2, 3], Init::Zeros)
            .unwrap_err();
        assert!(
            matches!(e, LearnError::MissingTensor { ref name, .. } if name == "v"),
            "{e}"
        );
        let e = Params::stored(&w)
            .get("w", &[3, 2], Init::Zeros)
            .unwrap_err();
        assert!(
            matches!(e, LearnError::BadTensor { ref found, .. } if found == &[2, 3]),
            "{e}"
        );
    }
}
