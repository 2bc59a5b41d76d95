//! The one `unsafe` boundary of the crate: loading a shared library and calling functions that
//! follow CasADi's generated-code convention.
//!
//! For a function `f` the library exports (with `casadi_int` = `I`, `casadi_real` = `double`):
//!
//! ```c
//! int f(const double** arg, double** res, I* iw, double* w, int mem);
//! int f_work(I* sz_arg, I* sz_res, I* sz_iw, I* sz_w);
//! I f_n_in(void);  I f_n_out(void);
//! const I* f_sparsity_in(I i);  const I* f_sparsity_out(I i);
//! void f_incref(void);  void f_decref(void);   /* optional */
//! int f_checkout(void);  void f_release(int);   /* optional */
//! ```
//!
//! A sparsity pattern is `[nrow, ncol, colind[0..=ncol], row[0..nnz]]` (compressed columns), or
//! `[nrow, ncol, 1]` for a dense matrix (a real `colind[0]` is always 0). The function reads
//! `arg[i]` (the nonzeros of input `i`, or zeros when null) and writes `res[i]` (skipped when
//! null), using `arg`, `res`, `iw` and `w` of the sizes `f_work` reports as scratch.
//!
//! What the safe side relies on, and how it is kept:
//! - The declared types match the library: `I` is chosen by [`IntWidth`]; before anything that
//!   depends on it, the first input's pattern header is read with it and a mismatch (an `int`
//!   library read as `long long` shows `nrow >= 2^32`; the reverse shows `ncol = 0`) is refused.
//!   Reading that header is in bounds either way (a pattern holds at least three integers).
//! - Patterns are read only up to bounds the caller gives (the model's `n` and `m`), so a
//!   broken library cannot make us read or allocate without limit.
//! - Every call passes buffers at least as long as the function's own patterns and work sizes
//!   say ([`FunctionInstance::call`] checks the lengths), so the generated code stays inside them.
//! - The library stays loaded while any function pointer into it lives (an `Arc` held next to
//!   the pointers), `incref` / `decref` bracket its use, and each model instance checks out its
//!   own CasADi memory (`checkout` / `release`, serialized by a mutex because CasADi's generated
//!   stack of memories is not thread-safe). Two instances may then evaluate on two threads at
//!   once; one instance is used through `&mut self` only.
//!
//! What cannot be checked: that the code really is what its symbols claim, and that
//! `casadi_real` is `double`. Loading a library runs its initializers: load only code you trust,
//! exactly as when linking it.

#![allow(unsafe_code)]

use std::ffi::c_int;
use std::path::{Path, PathBuf};
use std::sync::{Arc, Mutex};

use super::{CompiledModelError, IntWidth};

/// Largest scratch size (elements of `iw` or `w`, or pointers in `arg` / `res`) accepted from a
/// library's `_work` function: 2^27 (a gibibyte of doubles). Anything above is a broken library.
const MAX_WORK: i64 = 1 << 27;

/// A sparsity pattern in compressed-column form, checked against the bounds it was read with.
#[derive(Clone, Debug, PartialEq, Eq)]
pub(crate) struct Sparsity {
    pub nrow: usize,
    pub ncol: usize,
    /// `colind[j]..colind[j + 1]` are the nonzeros of column `j`.
    pub colind: Vec<usize>,
    /// Row of each nonzero.
    pub row: Vec<usize>,
}

impl Sparsity {
    /// Number of structural nonzeros.
    pub fn nnz(&self) -> usize {
        self.row.len()
    }
    /// Whether every entry is a structural nonzero, in column-major order.
    pub fn is_dense(&self) -> bool {
        self.nnz() == self.nrow * self.ncol
    }
}

/// The integer type of the generated code, as a Rust type.
trait CasadiInt: Copy + Default + Into<i64> + TryFrom<i64> + Send + 'static {}
impl CasadiInt for i32 {}
impl CasadiInt for i64 {}

fn wide<I: CasadiInt>(value: I) -> i64 {
    value.into()
}

type EvalFn<I> = unsafe extern "C" fn(*const *const f64, *const *mut f64, *mut I, *mut f64, c_int) -> c_int;
type WorkFn<I> = unsafe extern "C" fn(*mut I, *mut I, *mut I, *mut I) -> c_int;
type CountFn<I> = unsafe extern "C" fn() -> I;
type SparsityFn<I> = unsafe extern "C" fn(I) -> *const I;
type CheckoutFn = unsafe extern "C" fn() -> c_int;
type ReleaseFn = unsafe extern "C" fn(c_int);
type RefFn = unsafe extern "C" fn();

/// The function pointers of one generated function.
struct Symbols<I> {
    eval: EvalFn<I>,
    work: WorkFn<I>,
    n_in: CountFn<I>,
    n_out: CountFn<I>,
    sparsity_in: SparsityFn<I>,
    sparsity_out: SparsityFn<I>,
    checkout: Option<CheckoutFn>,
    release: Option<ReleaseFn>,
    decref: Option<RefFn>,
}

enum AnySymbols {
    I32(Symbols<i32>),
    I64(Symbols<i64>),
}

/// Runs `$e` with `$s` bound to the symbols of whichever integer width the library has.
macro_rules! with_symbols {
    ($symbols:expr, $s:ident => $e:expr) => {
        match $symbols {
            AnySymbols::I32($s) => $e,
            AnySymbols::I64($s) => $e,
        }
    };
}

/// A loaded library (kept alive by every function taken from it).
pub(crate) struct Library {
    lib: libloading::Library,
    path: PathBuf,
}

impl Library {
    /// Loads the shared library at `path`.
    pub fn open(path: &Path) -> Result<Arc<Self>, CompiledModelError> {
        // SAFETY: loading runs the library's initializers. The caller asked for this library to
        // be used as a model (see the module docs: load only code you trust); generated CasADi
        // code has no initializers of its own.
        let lib = unsafe { libloading::Library::new(path) }
            .map_err(|e| CompiledModelError::Load { path: path.to_path_buf(), reason: e.to_string() })?;
        Ok(Arc::new(Self { lib, path: path.to_path_buf() }))
    }

    /// The path it was loaded from.
    pub fn path(&self) -> &Path {
        &self.path
    }

    /// A symbol of type `T`, or `None` if the library does not export it.
    ///
    /// # Safety
    /// `T` must be the symbol's real type.
    unsafe fn symbol<T: Copy>(&self, name: &str) -> Option<T> {
        // SAFETY: forwarded to the caller; the value is copied out (a function pointer), and
        // every holder of it also holds an `Arc` of this library, so it never dangles.
        unsafe { self.lib.get::<T>(name.as_bytes()).ok().map(|s| *s) }
    }

    fn required<T: Copy>(&self, function: &str, suffix: &str) -> Result<T, CompiledModelError> {
        let name = format!("{function}{suffix}");
        // SAFETY: the types at the call sites are those of CasADi's convention (module docs),
        // with the integer width the caller declared; a wrong width is caught by `Function::new`
        // before any call whose result depends on it.
        unsafe { self.symbol::<T>(&name) }
            .ok_or_else(|| CompiledModelError::MissingSymbol { path: self.path.clone(), symbol: name })
    }

    fn optional<T: Copy>(&self, function: &str, suffix: &str) -> Option<T> {
        // SAFETY: as in `required`.
        unsafe { self.symbol::<T>(&format!("{function}{suffix}")) }
    }

    fn symbols<I: CasadiInt>(&self, function: &str) -> Result<Symbols<I>, CompiledModelError> {
        Ok(Symbols {
            eval: self.required(function, "")?,
            work: self.required(function, "_work")?,
            n_in: self.required(function, "_n_in")?,
            n_out: self.required(function, "_n_out")?,
            sparsity_in: self.required(function, "_sparsity_in")?,
            sparsity_out: self.required(function, "_sparsity_out")?,
            checkout: self.optional(function, "_checkout"),
            release: self.optional(function, "_release"),
            decref: self.optional(function, "_decref"),
        })
    }
}

/// Scratch sizes from `_work`.
#[derive(Clone, Copy, Debug)]
struct WorkSizes {
    arg: usize,
    res: usize,
    iw: usize,
    w: usize,
}

/// One generated function of a loaded library, shared by every instance that evaluates it.
pub(crate) struct Function {
    // Field order matters only for readability: `Drop` calls `decref` before the `Arc` of the
    // library is released.
    symbols: AnySymbols,
    name: String,
    n_in: usize,
    n_out: usize,
    inputs: Vec<Sparsity>,
    outputs: Vec<Sparsity>,
    work: WorkSizes,
    /// Serializes `checkout` / `release`: the generated memory stack is a plain static array.
    memories: Mutex<()>,
    library: Arc<Library>,
}

/// What the caller accepts for one input or output.
pub(crate) struct Slot {
    /// Its name in errors, e.g. `"x"`.
    pub label: &'static str,
    /// The largest `(nrow, ncol)`: patterns are read no further than that.
    pub max: (usize, usize),
    /// The accepted shapes, for the error.
    pub expected: String,
}

/// The slots the caller accepts, one list per accepted count (the function's count picks the
/// list).
pub(crate) struct Bounds<'a> {
    /// Accepted input lists.
    pub inputs: &'a [&'a [Slot]],
    /// Accepted output lists.
    pub outputs: &'a [&'a [Slot]],
}

fn pick<'a>(
    options: &'a [&'a [Slot]],
    value: i64,
    name: &str,
    what: &'static str,
) -> Result<&'a [Slot], CompiledModelError> {
    options.iter().copied().find(|o| o.len() as i64 == value).ok_or_else(|| CompiledModelError::Count {
        function: name.to_string(),
        what,
        expected: options.iter().map(|o| o.len().to_string()).collect::<Vec<_>>().join(" or "),
        actual: value,
    })
}

fn to_usize(value: i64, function: &str, what: &str) -> Result<usize, CompiledModelError> {
    usize::try_from(value).map_err(|_| CompiledModelError::MalformedSparsity {
        function: function.to_string(),
        which: what.to_string(),
        reason: format!("negative value {value}"),
    })
}

/// Reads the pattern at `sp` without going past `max` rows and columns.
///
/// # Safety
/// `sp` must point to a pattern of CasADi's format in integers of type `I`, or to at least
/// three integers whose first two hold a header larger than `slot.max` (then only those are
/// read).
unsafe fn read_sparsity<I: CasadiInt>(
    sp: *const I,
    slot: &Slot,
    function: &str,
    which: &str,
) -> Result<Sparsity, CompiledModelError> {
    let malformed = |reason: String| CompiledModelError::MalformedSparsity {
        function: function.to_string(),
        which: which.to_string(),
        reason,
    };
    if sp.is_null() {
        return Err(malformed("the library returned no pattern (a null pointer)".into()));
    }
    // SAFETY: a pattern holds at least its header and one more integer (caller's contract);
    // each later read is at an index the header and `colind`, already checked against `max`,
    // bound, so it stays inside a well-formed pattern.
    let at = |i: usize| -> i64 { unsafe { (*sp.add(i)).into() } };
    let nrow = to_usize(at(0), function, which)?;
    let ncol = to_usize(at(1), function, which)?;
    if nrow > slot.max.0 || ncol > slot.max.1 {
        return Err(CompiledModelError::Shape {
            function: function.to_string(),
            which: which.to_string(),
            expected: slot.expected.clone(),
            actual: (nrow, ncol),
        });
    }
    if at(2) == 1 && ncol > 0 {
        // The dense short form `[nrow, ncol, 1]`.
        let colind = (0..=ncol).map(|j| j * nrow).collect();
        let row = (0..ncol).flat_map(|_| 0..nrow).collect();
        return Ok(Sparsity { nrow, ncol, colind, row });
    }
    let mut colind = Vec::with_capacity(ncol + 1);
    for j in 0..=ncol {
        let c = to_usize(at(2 + j), function, which)?;
        let previous = colind.last().copied().unwrap_or(0);
        if (j == 0 && c != 0) || c < previous || c > nrow * ncol {
            return Err(malformed(format!("column pointer {j} is {c}, not in [{previous}, {}]", nrow * ncol)));
        }
        colind.push(c);
    }
    let nnz = colind[ncol];
    let mut row = Vec::with_capacity(nnz);
    for k in 0..nnz {
        let r = to_usize(at(3 + ncol + k), function, which)?;
        if r >= nrow {
            return Err(malformed(format!("nonzero {k} is in row {r} of {nrow}")));
        }
        row.push(r);
    }
    for j in 0..ncol {
        if row[colind[j]..colind[j + 1]].windows(2).any(|w| w[0] >= w[1]) {
            return Err(malformed(format!("the rows of column {j} are not strictly increasing")));
        }
    }
    Ok(Sparsity { nrow, ncol, colind, row })
}

impl Function {
    /// The function `name` of `library`, its counts, patterns and work sizes read and checked
    /// against `bounds` (one entry per expected input and output).
    pub fn new(
        library: &Arc<Library>,
        name: &str,
        width: IntWidth,
        bounds: &Bounds<'_>,
    ) -> Result<Arc<Self>, CompiledModelError> {
        let symbols = match width {
            IntWidth::I32 => AnySymbols::I32(library.symbols::<i32>(name)?),
            IntWidth::I64 => AnySymbols::I64(library.symbols::<i64>(name)?),
        };
        with_symbols!(&symbols, s => check_width(s, name, width))?;
        let (n_in, n_out) = with_symbols!(&symbols, s => {
            // SAFETY: convention functions without arguments (types as declared, width checked).
            let (a, b) = unsafe { (wide((s.n_in)()), wide((s.n_out)())) };
            (a, b)
        });
        let input_bounds = pick(bounds.inputs, n_in, name, "inputs")?;
        let output_bounds = pick(bounds.outputs, n_out, name, "outputs")?;
        let (n_in, n_out) = (input_bounds.len(), output_bounds.len());
        let mut inputs = Vec::with_capacity(n_in);
        let mut outputs = Vec::with_capacity(n_out);
        for (i, slot) in input_bounds.iter().enumerate() {
            let which = format!("input {i} ({})", slot.label);
            inputs.push(with_symbols!(&symbols, s => pattern(s.sparsity_in, i, slot, name, &which))?);
        }
        for (i, slot) in output_bounds.iter().enumerate() {
            let which = format!("output {i} ({})", slot.label);
            outputs.push(with_symbols!(&symbols, s => pattern(s.sparsity_out, i, slot, name, &which))?);
        }
        let work = with_symbols!(&symbols, s => work_sizes(s, name, n_in, n_out))?;
        let function = Arc::new(Self {
            symbols,
            name: name.to_string(),
            n_in,
            n_out,
            inputs,
            outputs,
            work,
            memories: Mutex::new(()),
            library: Arc::clone(library),
        });
        if let Some(incref) = library.optional::<RefFn>(name, "_incref") {
            // SAFETY: a convention function without arguments; `decref` is called in `Drop`.
            unsafe { incref() };
        }
        Ok(function)
    }

    /// The function's name in the library.
    pub fn name(&self) -> &str {
        &self.name
    }
    /// The library it lives in.
    pub fn library(&self) -> &Arc<Library> {
        &self.library
    }
    /// Number of inputs.
    pub fn inputs_len(&self) -> usize {
        self.n_in
    }
    /// Number of outputs.
    pub fn outputs_len(&self) -> usize {
        self.n_out
    }
    /// Pattern of input `i`.
    pub fn input(&self, i: usize) -> &Sparsity {
        &self.inputs[i]
    }
    /// Pattern of output `i`.
    pub fn output(&self, i: usize) -> &Sparsity {
        &self.outputs[i]
    }

    /// A new instance with its own memory and scratch.
    pub fn instance(self: &Arc<Self>) -> Result<FunctionInstance, CompiledModelError> {
        let mem = match with_symbols!(&self.symbols, s => s.checkout) {
            Some(checkout) => {
                let _guard = self.memories.lock().unwrap_or_else(|e| e.into_inner());
                // SAFETY: a convention function without arguments, serialized by the mutex.
                unsafe { checkout() }
            }
            None => 0,
        };
        if mem < 0 {
            return Err(CompiledModelError::Memory { function: self.name.clone(), code: mem });
        }
        let w = self.work;
        Ok(FunctionInstance {
            function: Arc::clone(self),
            mem,
            arg: vec![std::ptr::null(); w.arg.max(self.n_in)],
            res: vec![std::ptr::null_mut(); w.res.max(self.n_out)],
            iw: match &self.symbols {
                AnySymbols::I32(_) => IntScratch::I32(vec![0; w.iw.max(1)]),
                AnySymbols::I64(_) => IntScratch::I64(vec![0; w.iw.max(1)]),
            },
            w: vec![0.0; w.w.max(1)],
        })
    }
}

impl Drop for Function {
    fn drop(&mut self) {
        if let Some(decref) = with_symbols!(&self.symbols, s => s.decref) {
            // SAFETY: pairs the `incref` of `new`; the library is still loaded (`self.library`
            // is dropped after this body).
            unsafe { decref() };
        }
    }
}

/// Refuses a library whose integer width is not the declared one (module docs).
fn check_width<I: CasadiInt>(s: &Symbols<I>, name: &str, width: IntWidth) -> Result<(), CompiledModelError> {
    // SAFETY: a convention function; the argument 0 is the same bits in both widths.
    let sp = unsafe { (s.sparsity_in)(I::default()) };
    if sp.is_null() {
        return Ok(()); // reported by the pattern check with its context
    }
    // SAFETY: any pattern holds at least three integers of either width, so its first two
    // integers of type `I` are readable whatever the library's real width.
    let (first, second): (i64, i64) = unsafe { ((*sp).into(), (*sp.add(1)).into()) };
    let suspicious = match width {
        IntWidth::I64 => first >= (1 << 32),
        IntWidth::I32 => first > 0 && second == 0,
    };
    if suspicious {
        return Err(CompiledModelError::IntWidth { function: name.to_string(), declared: width });
    }
    Ok(())
}

fn pattern<I: CasadiInt>(
    f: SparsityFn<I>,
    i: usize,
    slot: &Slot,
    name: &str,
    which: &str,
) -> Result<Sparsity, CompiledModelError> {
    let index = I::try_from(i as i64).unwrap_or_default();
    // SAFETY: `i` is below the function's own input (or output) count, checked by the caller.
    let sp = unsafe { f(index) };
    // SAFETY: `sp` comes from the convention's sparsity function of the declared width.
    unsafe { read_sparsity(sp, slot, name, which) }
}

fn work_sizes<I: CasadiInt>(
    s: &Symbols<I>,
    name: &str,
    n_in: usize,
    n_out: usize,
) -> Result<WorkSizes, CompiledModelError> {
    let mut sizes = [I::default(); 4];
    let [a, r, iw, w] = &mut sizes;
    // SAFETY: the convention's `_work` writes one integer of type `I` through each pointer.
    let code = unsafe { (s.work)(a, r, iw, w) };
    if code != 0 {
        return Err(CompiledModelError::Memory { function: name.to_string(), code });
    }
    let check = |value: I, what: &'static str| -> Result<usize, CompiledModelError> {
        let value: i64 = value.into();
        if !(0..=MAX_WORK).contains(&value) {
            return Err(CompiledModelError::WorkSize { function: name.to_string(), what, size: value });
        }
        Ok(value as usize)
    };
    Ok(WorkSizes {
        arg: check(sizes[0], "arg")?.max(n_in),
        res: check(sizes[1], "res")?.max(n_out),
        iw: check(sizes[2], "iw")?,
        w: check(sizes[3], "w")?,
    })
}

enum IntScratch {
    I32(Vec<i32>),
    I64(Vec<i64>),
}

/// One checked-out memory of a function with its scratch: what a model instance evaluates with.
pub(crate) struct FunctionInstance {
    function: Arc<Function>,
    mem: c_int,
    /// Scratch pointer arrays: filled at each call with the caller's buffers, then unused.
    arg: Vec<*const f64>,
    res: Vec<*mut f64>,
    iw: IntScratch,
    w: Vec<f64>,
}

// SAFETY: the raw pointers in `arg` and `res` are overwritten before every call and never read
// by Rust; the memory `mem` belongs to this instance alone (checked out for it), and every
// evaluation goes through `&mut self`. The generated code keeps no thread-local state.
unsafe impl Send for FunctionInstance {}

// SAFETY: through `&self` an instance only reads its function's immutable description; the
// pointers, the scratch and the memory are touched only by `call(&mut self)` and `Drop`.
unsafe impl Sync for FunctionInstance {}

impl FunctionInstance {
    /// The function evaluated.
    pub fn function(&self) -> &Arc<Function> {
        &self.function
    }

    /// Evaluates the function: `inputs[i]` holds the nonzeros of input `i` (`None`: zeros) and
    /// `outputs[i]` receives those of output `i` (`None`: not computed). Every given buffer
    /// must hold at least its pattern's nonzeros. Returns the function's nonzero status code as
    /// an error.
    pub fn call(&mut self, inputs: &[Option<&[f64]>], outputs: &mut [Option<&mut [f64]>]) -> Result<(), c_int> {
        let f = &*self.function;
        assert!(inputs.len() == f.n_in && outputs.len() == f.n_out, "wrong number of buffers for {}", f.name);
        for (i, input) in inputs.iter().enumerate() {
            assert!(input.is_none_or(|b| b.len() >= f.inputs[i].nnz()), "input {i} of {} is too short", f.name);
            self.arg[i] = input.map_or(std::ptr::null(), <[f64]>::as_ptr);
        }
        for (i, output) in outputs.iter_mut().enumerate() {
            assert!(
                output.as_ref().is_none_or(|b| b.len() >= f.outputs[i].nnz()),
                "output {i} of {} is too short",
                f.name
            );
            self.res[i] = output.as_mut().map_or(std::ptr::null_mut(), |b| b.as_mut_ptr());
        }
        let code = match (&f.symbols, &mut self.iw) {
            // SAFETY: `arg` / `res` hold `n_in` / `n_out` valid pointers (or null) to buffers
            // at least as long as the patterns (asserted above), followed by scratch entries up
            // to the `_work` sizes; `iw` and `w` are as long as `_work` asked; `mem` is ours.
            (AnySymbols::I32(s), IntScratch::I32(iw)) => unsafe {
                (s.eval)(self.arg.as_ptr(), self.res.as_ptr(), iw.as_mut_ptr(), self.w.as_mut_ptr(), self.mem)
            },
            // SAFETY: as above.
            (AnySymbols::I64(s), IntScratch::I64(iw)) => unsafe {
                (s.eval)(self.arg.as_ptr(), self.res.as_ptr(), iw.as_mut_ptr(), self.w.as_mut_ptr(), self.mem)
            },
            _ => unreachable!("the scratch is made with the function's width"),
        };
        self.arg.iter_mut().for_each(|p| *p = std::ptr::null());
        self.res.iter_mut().for_each(|p| *p = std::ptr::null_mut());
        if code != 0 { Err(code) } else { Ok(()) }
    }
}

impl Drop for FunctionInstance {
    fn drop(&mut self) {
        if let Some(release) = with_symbols!(&self.function.symbols, s => s.release) {
            let _guard = self.function.memories.lock().unwrap_or_else(|e| e.into_inner());
            // SAFETY: returns the memory this instance checked out, once, serialized.
            unsafe { release(self.mem) };
        }
    }
}
