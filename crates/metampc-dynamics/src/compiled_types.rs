//! The vocabulary of compiled models that the crate's error needs: the width of the generated
//! code's `casadi_int`, and what can go wrong loading, compiling or evaluating a model. Kept
//! apart from `compiled.rs` so that the crate's error can hold it without importing the models.

use std::ffi::c_int;
use std::path::PathBuf;

use metampc_core::ErrorKind;

/// The C integer type `casadi_int` of the generated code.
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq, Hash)]
#[cfg_attr(feature = "serde", derive(serde::Serialize, serde::Deserialize))]
pub enum IntWidth {
    /// `int` (32 bits): acados generates its CasADi code with `casadi_int = int`.
    I32,
    /// `long long int` (64 bits): CasADi's default.
    #[default]
    I64,
}

/// What can go wrong loading, compiling or evaluating a compiled model.
#[derive(Debug, thiserror::Error)]
pub enum CompiledModelError {
    /// The shared library could not be loaded.
    #[error("cannot load {path}: {reason}")]
    Load {
        /// The library.
        path: PathBuf,
        /// The loader's message.
        reason: String,
    },
    /// A symbol of the calling convention is missing.
    #[error("{path} does not export `{symbol}` (is the function name right?)")]
    MissingSymbol {
        /// The library.
        path: PathBuf,
        /// The missing symbol.
        symbol: String,
    },
    /// The function has the wrong number of inputs or outputs.
    #[error("function `{function}` has {actual} {what}, expected {expected}")]
    Count {
        /// The function.
        function: String,
        /// `"inputs"` or `"outputs"`.
        what: &'static str,
        /// The accepted counts.
        expected: String,
        /// The function's count.
        actual: i64,
    },
    /// An input or output has the wrong shape.
    #[error("{which} of function `{function}`: expected {expected}, got {} x {}", actual.0, actual.1)]
    Shape {
        /// The function.
        function: String,
        /// Which argument, e.g. `"input 0 (x)"`.
        which: String,
        /// The accepted shapes.
        expected: String,
        /// The function's `(rows, columns)`.
        actual: (usize, usize),
    },
    /// An input is sparse: the model passes `x` and `u` as dense vectors.
    #[error("{which} of function `{function}` is sparse ({nnz} of {size} entries); inputs must be dense")]
    NotDense {
        /// The function.
        function: String,
        /// Which input.
        which: String,
        /// Its structural nonzeros.
        nnz: usize,
        /// Its entries.
        size: usize,
    },
    /// A sparsity pattern that is not CasADi's format.
    #[error("{which} of function `{function}` has a malformed sparsity pattern: {reason}")]
    MalformedSparsity {
        /// The function.
        function: String,
        /// Which argument.
        which: String,
        /// What is wrong.
        reason: String,
    },
    /// The library's `casadi_int` is not the declared width.
    #[error(
        "function `{function}` does not look like code with casadi_int of the declared width {declared:?} \
         (acados generates `int`: IntWidth::I32; CasADi's default is `long long int`: IntWidth::I64)"
    )]
    IntWidth {
        /// The function.
        function: String,
        /// The declared width.
        declared: IntWidth,
    },
    /// `_work` reported a scratch size out of range.
    #[error("function `{function}` asks for {size} entries of `{what}` scratch")]
    WorkSize {
        /// The function.
        function: String,
        /// Which scratch array.
        what: &'static str,
        /// The size reported.
        size: i64,
    },
    /// The generated code could not provide a memory (`checkout` or `_work` failed).
    #[error("function `{function}` could not provide a memory (status {code})")]
    Memory {
        /// The function.
        function: String,
        /// Its status.
        code: c_int,
    },
    /// The generated code returned a nonzero status.
    #[error("function `{function}` failed with status {code}")]
    Evaluation {
        /// The function.
        function: String,
        /// Its status.
        code: c_int,
    },
    /// No usable C compiler.
    #[error("no usable C compiler `{compiler}`: {reason} (set $CC or install cc)")]
    CompilerNotFound {
        /// The compiler tried.
        compiler: String,
        /// Why it is not usable.
        reason: String,
    },
    /// The compiler rejected the source.
    #[error("`{compiler}` failed on `{name}` ({status}):\n{stderr}")]
    CompileFailed {
        /// The compiler.
        compiler: String,
        /// The stem of the source.
        name: String,
        /// Its exit status.
        status: String,
        /// The end of its error output.
        stderr: String,
    },
    /// The compiler ran longer than allowed.
    #[error("`{compiler}` did not finish within {seconds} s")]
    CompileTimeout {
        /// The compiler.
        compiler: String,
        /// The limit.
        seconds: f64,
    },
    /// The caller interrupted the compilation.
    #[error("compilation interrupted")]
    Interrupted,
    /// The file system said no.
    #[error("{path}: {source}")]
    Io {
        /// The file or directory.
        path: PathBuf,
        /// The error.
        source: std::io::Error,
    },
}

impl CompiledModelError {
    /// What kind of failure this is: code or shapes that do not fit are a configuration error,
    /// a failing evaluation a solver error, the compiler and the file system I/O.
    pub fn kind(&self) -> ErrorKind {
        use CompiledModelError as C;
        match self {
            C::Memory { .. } | C::Evaluation { .. } => ErrorKind::Solver,
            C::CompilerNotFound { .. } | C::CompileTimeout { .. } | C::Io { .. } => ErrorKind::Io,
            C::Interrupted => ErrorKind::Interrupted,
            C::Load { .. }
            | C::MissingSymbol { .. }
            | C::Count { .. }
            | C::Shape { .. }
            | C::NotDense { .. }
            | C::MalformedSparsity { .. }
            | C::IntWidth { .. }
            | C::WorkSize { .. }
            | C::CompileFailed { .. } => ErrorKind::Configuration,
        }
    }
}
