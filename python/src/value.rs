//! One declaration per settings or report class. [`py_settings!`] and [`py_report!`] take the
//! class's fields with their types and docs, and generate what every such class has: the
//! getters, `__repr__`, `==` and a hash consistent with it, and the way it is rebuilt (settings:
//! the keyword constructor with the Rust defaults and `replace(**changes)`; reports: the private
//! `_restore(*fields)` that `metampc._pickle` calls). Each argument or field is converted by
//! [`crate::convert::FromPy`] for its type, so a declaration names the type and gets its checks
//! (a complex number, a negative count, a NaN where the type refuses it: the same errors
//! everywhere).

/// A hash for `__hash__` consistent with `==` on a value of floats: the hash of its Debug text
/// without minus signs, so that `0.0` and `-0.0`, which compare equal, hash alike.
pub(crate) fn hash(value: &impl std::fmt::Debug) -> u64 {
    use std::hash::{Hash, Hasher};
    let mut hasher = std::collections::hash_map::DefaultHasher::new();
    format!("{value:?}").replace('-', "").hash(&mut hasher);
    hasher.finish()
}

/// A settings class over the Rust struct `$rust`, frozen, with a keyword-only constructor whose
/// unset arguments (or `None`) keep the field of `default`:
///
/// ```text
/// py_settings! {
///     /// Class docs (the constructor's arguments).
///     "Name": PyName(RustType) {
///         default: RustType::default(),
///         validate: |s: &RustType| ...,      // optional: run by the constructor (and `replace`)
///         finish(inner) { ... }              // optional: adjusts `inner` before validation
///         fields {
///             /// Getter docs.
///             field: PyType,                 // read as `inner.field.into()`, set from `.into()`
///             other: PyType [|s| get, |s, v| set],   // or through these two closures
///         }
///         repr(s) format!(...);               // `s` is `&Self`
///         // further methods of the class
///     }
/// }
/// ```
///
/// The Python argument and the getter have the type `PyType`, converted from Python by
/// `FromPy` and to and from the Rust field by `From` (the macro writes those between `$py`
/// and `$rust`, so settings nest). `finish` and `validate` see the arguments by name.
macro_rules! py_settings {
    (@get $inner:expr, $field:ident) => { $inner.$field.clone().into() };
    (@get $inner:expr, $field:ident, $get:expr, $set:expr) => { ($get)($inner) };
    (@set $inner:ident, $field:ident, $value:ident) => { $inner.$field = $value.into() };
    (@set $inner:ident, $field:ident, $value:ident, $get:expr, $set:expr) => { ($set)(&mut $inner, $value) };
    (@raises) => { "    TypeError: If a name is not a field, or a value has the wrong type." };
    (@raises $validate:expr) => {
        "    TypeError: If a name is not a field.\n    ConfigurationError: If a new value is out of its range."
    };
    (
        $(#[$meta:meta])*
        $name:literal: $py:ident($rust:ty) {
            default: $default:expr,
            $(validate: $validate:expr,)?
            $(finish($fin:ident) $finish:block)?
            fields {
                $( $(#[$fmeta:meta])* $field:ident: $fty:ty $([$get:expr, $set:expr])?, )+
            }
            repr($s:ident) $repr:expr;
            $($extra:tt)*
        }
    ) => {
        $(#[$meta])*
        #[pyclass(module = "metampc._metampc", name = $name, frozen, eq, from_py_object)]
        #[derive(Clone, PartialEq)]
        pub struct $py {
            pub(crate) inner: $rust,
        }

        impl From<$rust> for $py {
            fn from(inner: $rust) -> Self {
                Self { inner }
            }
        }

        impl From<$py> for $rust {
            fn from(value: $py) -> Self {
                value.inner
            }
        }

        argument_class!($py, $name);

        impl $py {
            /// The fields, in the constructor's order.
            #[allow(dead_code)]
            pub(crate) const FIELDS: &'static [&'static str] = &[$(stringify!($field)),+];
        }

        #[pymethods]
        impl $py {
            #[new]
            #[pyo3(signature = (*, $($field = None),+))]
            #[allow(clippy::too_many_arguments, clippy::useless_conversion, unused_mut)]
            fn new(
                $( #[pyo3(from_py_with = crate::convert::arg::<Option<$fty>>)] $field: Option<$fty>, )+
            ) -> PyResult<Self> {
                let mut inner: $rust = $default;
                $( if let Some(value) = $field {
                    py_settings!(@set inner, $field, value $(, $get, $set)?);
                } )+
                $( let $fin = &mut inner; let () = $finish; )?
                $( ($validate)(&inner)?; )?
                Ok(Self { inner })
            }
            $(
                $(#[$fmeta])*
                #[getter]
                #[allow(clippy::clone_on_copy, clippy::useless_conversion)]
                fn $field(&self) -> $fty {
                    py_settings!(@get &self.inner, $field $(, $get, $set)?)
                }
            )+
            /// A copy with the fields named in `changes` replaced, checked as the constructor checks.
            ///
            /// Arguments:
            ///     changes: New values by field name, as the constructor's keyword arguments take them.
            ///
            /// Raises:
            #[doc = py_settings!(@raises $($validate)?)]
            #[pyo3(signature = (**changes))]
            fn replace<'py>(
                slf: &Bound<'py, Self>,
                changes: Option<&Bound<'py, pyo3::types::PyDict>>,
            ) -> PyResult<Bound<'py, PyAny>> {
                crate::convert::replaced(slf.as_any(), Self::FIELDS, changes)
            }
            /// The stub's types of the constructor, the fields and `replace` (see `crate::stub`).
            #[classattr]
            fn _stub_fields() -> crate::stub::Types {
                use crate::stub::StubType;
                crate::stub::fields($name, true, &[$( (stringify!($field), <$fty>::input(), <$fty>::output()) ),+])
            }
            fn __hash__(&self) -> u64 {
                crate::value::hash(&self.inner)
            }
            pub(crate) fn __repr__(&self) -> String {
                let $s = self;
                $repr
            }
            $($extra)*
        }
    };
}

/// A report class: frozen, its fields public (read-only attributes in Python), rebuilt by
/// `_restore(*fields)`:
///
/// ```text
/// py_report! {
///     /// Class docs.
///     "Name": PyName from rust::Report {   // `from ...` optional: `From` field by field
///         /// Attribute docs.
///         field: Type,
///     }
///     repr(s) format!(...);               // `s` is `&Self`
///     // further methods of the class
/// }
/// ```
macro_rules! py_report {
    (@from [] $py:ident { $($field:ident),+ }) => {};
    (@from [$rust:path] $py:ident { $($field:ident),+ }) => {
        impl From<$rust> for $py {
            #[allow(clippy::useless_conversion)]
            fn from(r: $rust) -> Self {
                Self { $( $field: r.$field.into(), )+ }
            }
        }
    };
    (
        $(#[$meta:meta])*
        $name:literal: $py:ident $(from $rust:path)? {
            $( $(#[$fmeta:meta])* $field:ident: $fty:ty, )+
        }
        repr($s:ident) $repr:expr;
        $($extra:tt)*
    ) => {
        $(#[$meta])*
        #[pyclass(module = "metampc._metampc", name = $name, frozen, get_all, eq, from_py_object)]
        #[derive(Clone, Copy, Debug, PartialEq)]
        pub struct $py {
            $( $(#[$fmeta])* pub $field: $fty, )+
        }

        argument_class!($py, $name);

        py_report!(@from [$($rust)?] $py { $($field),+ });

        #[pymethods]
        impl $py {
            /// Rebuilds a pickled or copied report from its fields, in their order (see
            /// `metampc._pickle`).
            #[staticmethod]
            #[allow(clippy::too_many_arguments)]
            fn _restore($( #[pyo3(from_py_with = crate::convert::arg::<$fty>)] $field: $fty, )+) -> Self {
                Self { $($field),+ }
            }
            /// The stub's types of the fields (see `crate::stub`).
            #[classattr]
            fn _stub_fields() -> crate::stub::Types {
                use crate::stub::StubType;
                crate::stub::fields($name, false, &[$( (stringify!($field), <$fty>::input(), <$fty>::output()) ),+])
            }
            fn __hash__(&self) -> u64 {
                crate::value::hash(self)
            }
            pub(crate) fn __repr__(&self) -> String {
                let $s = self;
                $repr
            }
            $($extra)*
        }
    };
}
