//! The types of `metampc/_metampc.pyi` that the runtime cannot tell. `python/tools/stubgen.py`
//! writes the stub from the runtime: names, parameter names, kinds and defaults (from each
//! `#[pyo3(signature)]`), docs and enumeration members; the types come from here.
//!
//! Each class carries its types as private class attributes named `_stub_*` (a hand-written
//! `_stub_types` beside its methods, `_stub_fields` from [`py_settings!`] and [`py_report!`]),
//! the module's functions as the module attribute `_stub_types`. An entry is
//! `(member, type)`: for a callable `"(name: T, ...) -> R"` with the parameters of its runtime
//! signature (defaults too, for a slot such as `__call__`, whose signature the runtime does not
//! keep), for a property `"T"`, or `"mut T"` when it has a setter. The generator fails when a
//! public member has no entry, or an entry's parameters are not the runtime's.

use pyo3::prelude::*;
use pyo3::types::PyDict;

/// A class's or the module's types, as its `_stub_*` attributes give them.
pub(crate) type Types = Vec<(&'static str, String)>;

/// The stub's type of a Rust field: what a constructor accepts (`input`) and what a getter
/// returns (`output`), e.g. `Sequence[float]` and `list[float]` for a `Vec<f64>`.
pub(crate) trait StubType {
    fn output() -> String;
    fn input() -> String {
        Self::output()
    }
}

macro_rules! stub_type {
    ($($rust:ty => $python:literal),+ $(,)?) => {
        $( impl StubType for $rust {
            fn output() -> String {
                $python.into()
            }
        } )+
    };
}

stub_type!(f64 => "float", u32 => "int", u64 => "int", usize => "int", bool => "bool", String => "str");

impl<T: StubType> StubType for Option<T> {
    fn output() -> String {
        format!("{} | None", T::output())
    }
    fn input() -> String {
        format!("{} | None", T::input())
    }
}

impl StubType for Vec<f64> {
    fn output() -> String {
        "list[float]".into()
    }
    fn input() -> String {
        "Sequence[float]".into()
    }
}

impl StubType for (f64, f64) {
    fn output() -> String {
        "tuple[float, float]".into()
    }
}

/// `StubType` of a class whose stub name is `$name`, e.g. a settings class nested in another.
macro_rules! stub_class {
    ($py:ty, $name:expr) => {
        impl crate::stub::StubType for $py {
            fn output() -> String {
                $name.into()
            }
        }
    };
}

/// A class that arguments take by value: `FromPy` by extraction, and the stub name `$name`.
macro_rules! argument_class {
    ($py:ty, $name:expr) => {
        impl crate::convert::FromPy for $py {
            fn from_py(obj: &Bound<'_, PyAny>) -> PyResult<Self> {
                obj.extract::<Self>().map_err(Into::into)
            }
        }

        stub_class!($py, $name);
    };
}

/// The `_stub_fields` of a value class: the keyword constructor's types, when it has one,
/// then each field's.
pub(crate) fn fields(class: &str, constructor: bool, fields: &[(&'static str, String, String)]) -> Types {
    let mut out = Types::new();
    if constructor {
        // Every argument may be left out or `None`, which keeps the default.
        let optional =
            |input: &str| if input.ends_with(" | None") { input.to_string() } else { format!("{input} | None") };
        let args: Vec<String> = fields.iter().map(|(name, input, _)| format!("{name}: {}", optional(input))).collect();
        out.push(("__new__", format!("({}) -> {class}", args.join(", "))));
    }
    out.extend(fields.iter().map(|(name, _, output)| (*name, output.clone())));
    if constructor {
        out.push(("replace", format!("(changes: Any) -> {class}")));
    }
    out
}

/// Adds each function to the module, with its stub type: `add_functions!(m, f: "(...) -> R", ...)`.
macro_rules! add_functions {
    ($m:ident, $($function:ident: $ty:literal),+ $(,)?) => {
        $( $m.add_function(wrap_pyfunction!($function, $m)?)?; )+
        crate::stub::add_types($m, &[$((stringify!($function), $ty)),+])?;
    };
}

/// Adds the types of some module functions to the module's `_stub_types`.
pub(crate) fn add_types(m: &Bound<'_, PyModule>, types: &[(&str, &str)]) -> PyResult<()> {
    let table = match m.getattr("_stub_types") {
        Ok(table) => table.cast_into::<PyDict>()?,
        Err(_) => {
            let table = PyDict::new(m.py());
            m.setattr("_stub_types", &table)?;
            table
        }
    };
    for (name, ty) in types {
        table.set_item(name, ty)?;
    }
    Ok(())
}
