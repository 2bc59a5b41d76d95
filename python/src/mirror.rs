//! One definition per Python enum. [`mirror_enum!`] declares the class and its conversions to
//! and from the Rust enum it mirrors, member by member, so that the two cannot drift apart:
//! each conversion is an exhaustive match, and a Rust variant without a Python member does not
//! compile. Enums whose Rust side carries data (`SolverStatus`, `SqpStatus`, `EpisodeStatus`)
//! are mirrored as tags: the same class without the conversions, which their reports write.
//! Each member's doc comment is written once, on the member: the class's `Members:` section is
//! made from them, so a member cannot go undocumented.

/// `"Name": PyName <=> RustName { MEMBER = Variant, ... }`, or `"Name": PyName { MEMBER, ... }`
/// for a tag. The enum's doc comment goes through to Python, followed by a `Members:` section
/// of the members' doc comments (each member needs one).
macro_rules! mirror_enum {
    (
        $(#[doc = $doc:literal])*
        $name:literal: $py:ident <=> $rust:ident {
            $( #[doc = $first:literal] $(#[doc = $rest:literal])* $member:ident = $variant:ident, )+
        }
    ) => {
        mirror_enum! { $(#[doc = $doc])* $name: $py { $( #[doc = $first] $(#[doc = $rest])* $member, )+ } }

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
        $(#[doc = $doc:literal])*
        $name:literal: $py:ident {
            $( #[doc = $first:literal] $(#[doc = $rest:literal])* $member:ident, )+
        }
    ) => {
        $(#[doc = $doc])*
        #[doc = ""]
        #[doc = " Members:"]
        // pyo3 strips the one space after `///` from literal lines only: these carry their indent.
        $(
            #[doc = concat!("    ", stringify!($member), ":", $first)]
            $( #[doc = concat!("       ", $rest)] )*
        )+
        #[allow(clippy::upper_case_acronyms, non_camel_case_types)]
        #[pyclass(module = "metampc._metampc", name = $name, eq, eq_int, hash, frozen, from_py_object)]
        #[derive(Clone, Copy, Debug, PartialEq, Eq, Hash)]
        pub enum $py {
            $( #[doc = $first] $(#[doc = $rest])* $member, )+
        }

        argument_class!($py, $name);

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
