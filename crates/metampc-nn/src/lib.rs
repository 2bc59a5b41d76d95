//! metampc's neural core: the residual network of the adaptive MPC and everything that trains it.
//!
//! - [`Mlp`]: multilayer perceptrons whose parameters are one flat vector in the layout of torch's
//!   `nn.Sequential` state_dict; batch forward, backward (parameter and input gradients), the input
//!   Jacobian of one sample, and exact Hessian-vector products, all in preallocated [`Workspace`]s.
//! - [`Loss`]: MSE, L1 and Huber, mean-reduced as torch.
//! - [`Optimizer`]s [`Sgd`] and [`Adam`] with torch's exact update rules and a refusal to take a
//!   non-finite step.
//! - [`Maml`]: exact second-order (or first-order) MAML with an Adam outer loop, tasks in parallel
//!   with thread-count-independent results.
//! - [`FineTuner`]: the online few-step adaptation, full-batch optimizer steps on [`Samples`].
//! - [`io`]: weights as safetensors with the architecture in the metadata.
//! - [`simd`]: the instruction set of the kernels, chosen at run time (AVX-512, AVX2 + FMA or
//!   baseline x86-64), with bitwise identical results on each.
//! - [`Real`]: every network, workspace, optimizer, fine-tuner and meta-learner computes in
//!   `f64` (the default type parameter) or in `f32` (`Mlp::<f32>`, torch's default dtype): the
//!   same kernels with twice the numbers per vector register. Settings and reports stay `f64`.
//!
//! The crate knows nothing about control or simulation.

mod activation;
mod error;
mod finetune;
pub mod io;
mod kernels;
mod loss;
mod maml;
mod mlp;
mod optim;
pub mod simd;

pub use activation::Activation;
pub use error::{NnError, Result, Shape};
pub use finetune::{FineTuner, FitReport, Samples};
pub use loss::Loss;
pub use maml::{Maml, MamlConfig, MamlOrder, MetaStepReport, SupportQuery, TaskSplit};
pub use metampc_core::{Dtype, Real};
pub use mlp::{Architecture, Mlp, Workspace};
pub use optim::{Adam, AdamConfig, Optimizer, Sgd, SgdConfig};
pub use simd::SimdPath;
