//! One definition per Python enum. [`mirror_enum!`] declares the class and its conversions to
//! and from the Rust enum it mirrors, member by member, so that the two cannot drift apart:
//! each conversion is an exhaustive match, and a Rust variant without a Python member does not
//! compile. Enums whose Rust side carries data (`SolverStatus`, `SqpStatus`, `EpisodeStatus`)
//! are mirrored as tags: the same class without the conversions, which their reports write.

/// `"Name": PyName <=> RustName { MEMBER = Variant, ... }`, or `"Name": PyName { MEMBER, ... }`
/// for a tag; doc comments on the enum and its members go through to Python.
macro_rules! mirror_enum {
    (
        $(#[$meta:meta])*
        $name:literal: $py:ident <=> $rust:ident {
            $( $(#[$member_meta:meta])* $member:ident = $variant:ident, )+
        }
    ) => {
        mirror_enum! { $(#[$meta])* $name: $py { $( $(#[$member_meta])* $member, )+ } }

        impl From<$py> for $rust {
            fn from(value: $py) -> Self {
                match value {
                    $( $py::$member => $rust::$variant, )+
                }
            }
        }

        impl From<$rust> for $py {
            fn from(value: $rust) -> Self {
                match value {
                    $( $rust::$variant => $py::$member, )+
                }
            }
        }
    };
    (
        $(#[$meta:meta])*
        $name:literal: $py:ident {
            $( $(#[$member_meta:meta])* $member:ident, )+
        }
    ) => {
        $(#[$meta])*
        #[allow(clippy::upper_case_acronyms, non_camel_case_types)]
        #[pyclass(module = "metampc._metampc", name = $name, eq, eq_int, hash, frozen, from_py_object)]
        #[derive(Clone, Copy, Debug, PartialEq, Eq, Hash)]
        pub enum $py {
            $( $(#[$member_meta])* $member, )+
        }

        impl crate::convert::FromPy for $py {
            fn from_py(obj: &Bound<'_, PyAny>) -> PyResult<Self> {
                obj.extract::<Self>().map_err(Into::into)
            }
        }

        stub_class!($py, $name);

        impl $py {
            /// The member's name, as Python spells it (for reprs).
            #[allow(dead_code)]
            pub(crate) fn name(self) -> &'static str {
                match self {
                    $( $py::$member => stringify!($member), )+
                }
            }
        }
    };
}
