//! Weights on disk as safetensors, readable by `safetensors.torch.load_file`.
//!
//! Tensors are named as the `state_dict` of torch's `nn.Sequential(Linear, act, Linear, ...)`:
//! the `l`-th linear layer is module `2 l`, so its tensors are `"{2l}.weight"` (`out x in`) and
//! `"{2l}.bias"`; a loaded dict goes straight into `model.load_state_dict`. The header metadata
//! records `format` (`metampc-mlp/1`), `layer_sizes` (a JSON array), `activation` and `checksum`
//! (FNV-1a over the parameters' little-endian bytes as stored: F64 for an `f64` network, F32 for
//! an `f32` one), plus any caller metadata.
//!
//! Loading checks everything it can: the safetensors header (a truncated file fails here), the
//! `format` (absent in files torch wrote; any other value is refused), `layer_sizes` against the
//! limits of [`metampc_core::limits`], the dtype (F64 or F32, whichever the network being loaded
//! computes in: an F32 file widens exactly into an `f64` network, an F64 file rounds to nearest
//! into an `f32` one), every
//! tensor's shape and byte length against `layer_sizes` *before* anything is allocated, the
//! checksum (a corrupted payload fails here), finiteness of every weight, and, with
//! [`load_into`], that the file's architecture is the one expected.

use std::collections::HashMap;
use std::path::Path;

use metampc_core::Real;
use safetensors::tensor::{Dtype, SafeTensors, TensorView};

use crate::activation::Activation;
use crate::error::{NnError, Result, check_finite};
use crate::mlp::{Architecture, Mlp};

/// Value of the `format` metadata key.
pub const FORMAT: &str = "metampc-mlp/1";

const RESERVED: [&str; 4] = ["format", "layer_sizes", "activation", "checksum"];

fn invalid(msg: impl Into<String>) -> NnError {
    NnError::InvalidWeights(msg.into())
}

/// FNV-1a (64-bit) of the parameters' little-endian bytes (4 per `f32`, 8 per `f64`).
pub fn checksum<T: Real>(params: &[T]) -> u64 {
    let mut hash = metampc_core::files::FNV_OFFSET;
    metampc_core::files::fnv1a_extend(&mut hash, &le_bytes(params));
    hash
}

/// Serializes `mlp` with optional extra metadata (keys other than the reserved four).
pub fn to_bytes<T: Real>(mlp: &Mlp<T>, extra: &HashMap<String, String>) -> Result<Vec<u8>> {
    let arch = mlp.architecture();
    let params = mlp.params();
    let mut metadata: HashMap<String, String> =
        extra.iter().filter(|(k, _)| !RESERVED.contains(&k.as_str())).map(|(k, v)| (k.clone(), v.clone())).collect();
    metadata.insert("format".into(), FORMAT.into());
    metadata.insert("layer_sizes".into(), serde_json::to_string(arch.sizes()).map_err(|e| invalid(e.to_string()))?);
    metadata.insert("activation".into(), arch.activation().name().into());
    metadata.insert("checksum".into(), format!("{:016x}", checksum(params)));
    let mut buffers: Vec<(String, Vec<usize>, Vec<u8>)> = Vec::with_capacity(2 * arch.num_layers());
    for l in 0..arch.num_layers() {
        let (fan_in, fan_out) = (arch.sizes()[l], arch.sizes()[l + 1]);
        buffers.push((format!("{}.weight", 2 * l), vec![fan_out, fan_in], le_bytes(&params[arch.weight_range(l)])));
        buffers.push((format!("{}.bias", 2 * l), vec![fan_out], le_bytes(&params[arch.bias_range(l)])));
    }
    let mut views = Vec::with_capacity(buffers.len());
    for (name, shape, bytes) in &buffers {
        views.push((
            name.clone(),
            TensorView::new(file_dtype::<T>(), shape.clone(), bytes).map_err(|e| invalid(e.to_string()))?,
        ));
    }
    safetensors::serialize(views, Some(metadata)).map_err(|e| invalid(e.to_string()))
}

/// The safetensors dtype that stores `T`.
fn file_dtype<T: Real>() -> Dtype {
    match T::DTYPE {
        metampc_core::Dtype::Float32 => Dtype::F32,
        metampc_core::Dtype::Float64 => Dtype::F64,
    }
}

fn le_bytes<T: Real>(values: &[T]) -> Vec<u8> {
    // `T` is `f32` or `f64` (its `DTYPE` says which), so each cast is to the type itself.
    match T::DTYPE {
        metampc_core::Dtype::Float32 => {
            pulp::bytemuck::cast_slice::<T, f32>(values).iter().flat_map(|v| v.to_le_bytes()).collect()
        }
        metampc_core::Dtype::Float64 => {
            pulp::bytemuck::cast_slice::<T, f64>(values).iter().flat_map(|v| v.to_le_bytes()).collect()
        }
    }
}

/// Reads an `f64` MLP and the file's extra metadata from safetensors bytes.
pub fn from_bytes(bytes: &[u8]) -> Result<(Mlp, HashMap<String, String>)> {
    from_bytes_as(bytes)
}

/// [`from_bytes`] for a network computing in `T` (`from_bytes_as::<f32>`).
pub fn from_bytes_as<T: Real>(bytes: &[u8]) -> Result<(Mlp<T>, HashMap<String, String>)> {
    let (_, header) = SafeTensors::read_metadata(bytes).map_err(|e| {
        invalid(format!("unreadable safetensors header ({e}); the file may be truncated or not a safetensors file"))
    })?;
    let tensors = SafeTensors::deserialize(bytes).map_err(|e| invalid(format!("{e}; the file may be truncated")))?;
    let metadata = header.metadata().clone().unwrap_or_default();
    // Files written by torch carry no `format`; a file that names one must name this one.
    if let Some(format) = metadata.get("format").filter(|f| *f != FORMAT) {
        return Err(invalid(format!("format {format:?} is not {FORMAT:?} (a newer metampc, or not metampc weights)")));
    }
    let activation = match metadata.get("activation") {
        Some(name) => Activation::from_name(name).ok_or_else(|| invalid(format!("unknown activation {name:?}")))?,
        None => {
            return Err(invalid(
                "no `activation` in the metadata (torch users: pass metadata={'activation': 'relu', ...} to save_file)",
            ));
        }
    };
    let sizes: Vec<usize> = match metadata.get("layer_sizes") {
        Some(text) => serde_json::from_str(text).map_err(|e| invalid(format!("bad layer_sizes {text:?}: {e}")))?,
        None => infer_sizes(&tensors)?,
    };
    let arch = Architecture::new(&sizes, activation)?;
    let expected_tensors = 2 * arch.num_layers();
    if tensors.len() != expected_tensors {
        return Err(invalid(format!(
            "{} tensors for layer sizes {sizes:?}, which need {expected_tensors}",
            tensors.len()
        )));
    }
    // The metadata must agree with the tensors themselves (names, shapes, dtypes, byte lengths)
    // before the parameter vector is allocated: a small file cannot claim a huge network.
    let mut views = Vec::with_capacity(expected_tensors);
    for l in 0..arch.num_layers() {
        let (fan_in, fan_out) = (sizes[l], sizes[l + 1]);
        views.push(checked_view(&tensors, &format!("{}.weight", 2 * l), &[fan_out, fan_in])?);
        views.push(checked_view(&tensors, &format!("{}.bias", 2 * l), &[fan_out])?);
    }
    let mut params = vec![T::ZERO; arch.num_params()];
    for l in 0..arch.num_layers() {
        read_tensor(&views[2 * l], &mut params[arch.weight_range(l)]);
        read_tensor(&views[2 * l + 1], &mut params[arch.bias_range(l)]);
    }
    if let Some(stored) = metadata.get("checksum") {
        // Over the bytes as stored (the tensors in parameter order), whatever `T` is.
        let mut hash = metampc_core::files::FNV_OFFSET;
        for view in &views {
            metampc_core::files::fnv1a_extend(&mut hash, view.data());
        }
        let actual = format!("{hash:016x}");
        if *stored != actual {
            return Err(invalid(format!(
                "checksum mismatch (stored {stored}, computed {actual}): the file is corrupted"
            )));
        }
    }
    check_finite("weights in file", &params)?;
    let extra = metadata.into_iter().filter(|(k, _)| !RESERVED.contains(&k.as_str())).collect();
    Ok((Mlp::from_params(arch, params)?, extra))
}

fn infer_sizes(tensors: &SafeTensors<'_>) -> Result<Vec<usize>> {
    let mut sizes = Vec::new();
    for l in 0.. {
        let Ok(w) = tensors.tensor(&format!("{}.weight", 2 * l)) else {
            break;
        };
        let shape = w.shape();
        if shape.len() != 2 {
            return Err(invalid(format!("tensor {}.weight has shape {shape:?}, expected 2-D", 2 * l)));
        }
        if l == 0 {
            sizes.push(shape[1]);
        }
        sizes.push(shape[0]);
    }
    if sizes.is_empty() {
        return Err(invalid("no tensor named 0.weight"));
    }
    Ok(sizes)
}

/// The tensor `name`, checked to be F64 or F32 of `shape` with exactly the bytes that implies.
fn checked_view<'a>(tensors: &'a SafeTensors<'a>, name: &str, shape: &[usize]) -> Result<TensorView<'a>> {
    let view = tensors.tensor(name).map_err(|_| invalid(format!("missing tensor {name}")))?;
    if view.shape() != shape {
        return Err(NnError::ArchitectureMismatch {
            expected: format!("{name} of shape {shape:?}"),
            actual: format!("{:?}", view.shape()),
        });
    }
    let width = match view.dtype() {
        Dtype::F64 => 8,
        Dtype::F32 => 4,
        other => return Err(invalid(format!("tensor {name} has dtype {other:?}; expected F64 or F32"))),
    };
    let needed = shape.iter().product::<usize>() * width;
    if view.data().len() != needed {
        return Err(invalid(format!("tensor {name} holds {} bytes, its shape needs {needed}", view.data().len())));
    }
    Ok(view)
}

/// Converts the checked tensor `view` into `out` (whose length its shape gives): exact from F32
/// or into `f64`, rounded to nearest from F64 into `f32`.
fn read_tensor<T: Real>(view: &TensorView<'_>, out: &mut [T]) {
    let data = view.data();
    if view.dtype() == Dtype::F64 {
        for (o, chunk) in out.iter_mut().zip(data.chunks_exact(8)) {
            *o = T::from_f64(f64::from_le_bytes([
                chunk[0], chunk[1], chunk[2], chunk[3], chunk[4], chunk[5], chunk[6], chunk[7],
            ]));
        }
    } else {
        for (o, chunk) in out.iter_mut().zip(data.chunks_exact(4)) {
            *o = T::from_f64(f64::from(f32::from_le_bytes([chunk[0], chunk[1], chunk[2], chunk[3]])));
        }
    }
}

/// Saves `mlp` to `path` (written to a temporary sibling, then renamed into place; see
/// [`metampc_core::files::replace_file`]: only a regular file is replaced, and a failed save
/// leaves no temporary file).
pub fn save<T: Real>(mlp: &Mlp<T>, path: impl AsRef<Path>) -> Result<()> {
    save_with_metadata(mlp, path, &HashMap::new())
}

/// Saves `mlp` with extra metadata.
pub fn save_with_metadata<T: Real>(
    mlp: &Mlp<T>,
    path: impl AsRef<Path>,
    extra: &HashMap<String, String>,
) -> Result<()> {
    let bytes = to_bytes(mlp, extra)?;
    Ok(metampc_core::files::replace_file(path.as_ref(), &bytes)?)
}

/// Loads an `f64` MLP (any architecture) from `path`.
pub fn load(path: impl AsRef<Path>) -> Result<Mlp> {
    load_as(path)
}

/// [`load`] for a network computing in `T` (`load_as::<f32>`).
pub fn load_as<T: Real>(path: impl AsRef<Path>) -> Result<Mlp<T>> {
    Ok(load_with_metadata_as(path)?.0)
}

/// Loads an `f64` MLP and its extra metadata from `path`.
pub fn load_with_metadata(path: impl AsRef<Path>) -> Result<(Mlp, HashMap<String, String>)> {
    load_with_metadata_as(path)
}

/// [`load_with_metadata`] for a network computing in `T`.
pub fn load_with_metadata_as<T: Real>(path: impl AsRef<Path>) -> Result<(Mlp<T>, HashMap<String, String>)> {
    let path = path.as_ref();
    let bytes = metampc_core::files::read_file(path).map_err(|e| match e {
        metampc_core::FileError::Io { path, source } => NnError::Io { path, source },
        other => NnError::File(other),
    })?;
    from_bytes_as(&bytes)
}

/// Loads weights from `path` into `mlp`, which must have the file's architecture; on any error
/// `mlp` keeps its weights.
pub fn load_into<T: Real>(mlp: &mut Mlp<T>, path: impl AsRef<Path>) -> Result<()> {
    let loaded = load_as::<T>(path)?;
    if loaded.architecture() != mlp.architecture() {
        return Err(NnError::ArchitectureMismatch {
            expected: mlp.architecture().describe(),
            actual: loaded.architecture().describe(),
        });
    }
    mlp.set_params(loaded.params())
}
