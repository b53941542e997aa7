//! Node parameters declared once, as typed structs ([`parameters!`]): each field's name, type,
//! default, unit, range, whether it is read at start-up only, and its doc, as `ros2 param describe`
//! would give them. The ROS layer ([`super::RosNode`]) declares them, checks every override and
//! every `ros2 param set` against type and range, and reads them back into the struct; `--help`
//! prints them; a test checks docs/parameters.md against them. A wrong name or type is an error,
//! never a silent 0, NaN or "".

pub use super::args::ParamValue;

/// What a parameter may hold beyond its type.
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum Range {
    Any,
    /// `lo <= value <= hi` (an integer or a double).
    Between(f64, f64),
    /// `lo < value <= hi` (a double).
    Above(f64, f64),
    /// `lo <= value`.
    AtLeast(f64),
    /// The "follow the default source" value `special`, or `lo <= value <= hi`.
    OrBetween(f64, f64, f64),
    /// One of these strings.
    OneOf(&'static [&'static str]),
}

impl Range {
    fn admits(&self, v: &ParamValue) -> bool {
        let number = match v {
            ParamValue::Integer(i) => Some(*i as f64),
            ParamValue::Double(d) => Some(*d),
            _ => None,
        };
        match (self, number, v) {
            (Range::Any, ..) => true,
            (Range::Between(lo, hi), Some(x), _) => (*lo..=*hi).contains(&x),
            (Range::Above(lo, hi), Some(x), _) => x > *lo && x <= *hi,
            (Range::AtLeast(lo), Some(x), _) => x >= *lo,
            (Range::OrBetween(special, lo, hi), Some(x), _) => x == *special || (*lo..=*hi).contains(&x),
            (Range::OneOf(options), _, ParamValue::String(s)) => options.contains(&s.as_str()),
            _ => false,
        }
    }

    /// As the error messages, `--help` and docs/parameters.md say it.
    pub fn describe(&self) -> String {
        match self {
            Range::Any => "any".into(),
            Range::Between(lo, hi) => format!("{lo}..={hi}"),
            Range::Above(lo, hi) => format!("> {lo} and <= {hi}"),
            Range::AtLeast(lo) => format!(">= {lo}"),
            Range::OrBetween(special, lo, hi) => format!("{special} or {lo}..={hi}"),
            Range::OneOf(options) => options.join(" or "),
        }
    }
}

/// Whether `ros2 param set` may change a parameter after start-up.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Access {
    /// Read once at start-up; a later set is refused with that reason.
    Startup,
    /// Settable at run time (the node acts on the change).
    Settable,
}

/// One declared parameter.
#[derive(Debug, Clone, PartialEq)]
pub struct Param {
    pub name: &'static str,
    pub default: ParamValue,
    /// "" for none.
    pub unit: &'static str,
    pub range: Range,
    pub access: Access,
    pub doc: String,
}

#[derive(Debug, Clone, PartialEq, thiserror::Error)]
pub enum ParamError {
    #[error("parameter {name}: expected {expected}, got {got}")]
    Type { name: String, expected: &'static str, got: String },
    #[error("parameter {name}: expected {range}, got {got}")]
    Range { name: String, range: String, got: String },
    #[error("parameter {name}: not declared by this node")]
    Undeclared { name: String },
}

/// A value as the messages show it (strings quoted).
fn shown(v: &ParamValue) -> String {
    match v {
        ParamValue::Bool(b) => b.to_string(),
        ParamValue::Integer(i) => i.to_string(),
        ParamValue::Double(d) => format!("{d:?}"),
        ParamValue::String(s) => format!("{:?}", mavteam_core::clip(s, 200)),
        other => format!("{other:?}"),
    }
}

pub fn type_label(v: &ParamValue) -> &'static str {
    match v {
        ParamValue::Bool(_) => "a bool",
        ParamValue::Integer(_) => "an integer",
        ParamValue::Double(_) => "a double",
        ParamValue::String(_) => "a string",
        ParamValue::BoolArray(_) => "a bool array",
        ParamValue::IntegerArray(_) => "an integer array",
        ParamValue::DoubleArray(_) => "a double array",
        ParamValue::StringArray(_) => "a string array",
    }
}

impl Param {
    /// `given` as this parameter's value, or why not. At start-up (`coerce`) an integer is taken for
    /// a double, as ROS reads `-p rate:=50`; `ros2 param set` must give the declared type.
    pub fn accept(&self, given: ParamValue, coerce: bool) -> Result<ParamValue, ParamError> {
        let value = match (&self.default, given) {
            (ParamValue::Double(_), ParamValue::Integer(i)) if coerce => ParamValue::Double(i as f64),
            (d, g) if std::mem::discriminant(d) == std::mem::discriminant(&g) => g,
            (d, g) => return Err(ParamError::Type { name: self.name.into(), expected: type_label(d), got: format!("{} ({})", type_label(&g), shown(&g)) }),
        };
        if self.range.admits(&value) {
            Ok(value)
        } else {
            let unit = if self.unit.is_empty() { String::new() } else { format!(" {}", self.unit) };
            Err(ParamError::Range { name: self.name.into(), range: format!("{}{unit}", self.range.describe()), got: shown(&value) })
        }
    }

    /// The type as docs/parameters.md names it.
    pub fn type_name(&self) -> &'static str {
        match self.default {
            ParamValue::Bool(_) => "bool",
            ParamValue::Integer(_) => "integer",
            ParamValue::Double(_) => "double",
            ParamValue::String(_) => "string",
            ParamValue::StringArray(_) => "string array",
            _ => "array",
        }
    }

    /// The default as docs/parameters.md writes it (`""` for the empty string, doubles with a point).
    pub fn default_text(&self) -> String {
        match &self.default {
            ParamValue::String(s) if s.is_empty() => "\"\"".into(),
            ParamValue::String(s) => s.clone(),
            ParamValue::StringArray(v) => format!("[{}]", v.join(", ")),
            other => shown(other),
        }
    }
}

/// A Rust type a parameter field can have.
pub trait Kind: Sized {
    fn to_value(&self) -> ParamValue;
    fn from_value(v: &ParamValue) -> Option<Self>;
}

impl Kind for bool {
    fn to_value(&self) -> ParamValue {
        ParamValue::Bool(*self)
    }
    fn from_value(v: &ParamValue) -> Option<Self> {
        match v {
            ParamValue::Bool(b) => Some(*b),
            _ => None,
        }
    }
}

impl Kind for f64 {
    fn to_value(&self) -> ParamValue {
        ParamValue::Double(*self)
    }
    fn from_value(v: &ParamValue) -> Option<Self> {
        match v {
            ParamValue::Double(d) => Some(*d),
            _ => None,
        }
    }
}

impl Kind for String {
    fn to_value(&self) -> ParamValue {
        ParamValue::String(self.clone())
    }
    fn from_value(v: &ParamValue) -> Option<Self> {
        match v {
            ParamValue::String(s) => Some(s.clone()),
            _ => None,
        }
    }
}

impl Kind for Vec<String> {
    fn to_value(&self) -> ParamValue {
        ParamValue::StringArray(self.clone())
    }
    fn from_value(v: &ParamValue) -> Option<Self> {
        match v {
            ParamValue::StringArray(s) => Some(s.clone()),
            _ => None,
        }
    }
}

/// Integer fields: ROS integers are i64; an unsigned field's range keeps it non-negative.
macro_rules! integer_kind {
    ($($t:ty),*) => {$(
        impl Kind for $t {
            fn to_value(&self) -> ParamValue {
                ParamValue::Integer(i64::try_from(*self).unwrap_or(i64::MAX))
            }
            fn from_value(v: &ParamValue) -> Option<Self> {
                match v {
                    ParamValue::Integer(i) => <$t>::try_from(*i).ok(),
                    _ => None,
                }
            }
        }
    )*};
}
integer_kind!(i64, u32, u64, usize);

/// A node's parameter struct ([`parameters!`] writes the impl).
pub trait Parameters: Sized {
    /// Every field as a declaration, in field order.
    fn declarations() -> Vec<Param>;
    /// The struct from the node's current values (`get` by name).
    fn read(get: &dyn Fn(&str) -> Option<ParamValue>) -> Result<Self, ParamError>;
}

/// One field of [`Parameters::read`]: present and of the field's type.
pub fn field<T: Kind>(name: &str, get: &dyn Fn(&str) -> Option<ParamValue>) -> Result<T, ParamError> {
    let v = get(name).ok_or_else(|| ParamError::Undeclared { name: name.into() })?;
    T::from_value(&v).ok_or_else(|| ParamError::Type {
        name: name.into(),
        expected: std::any::type_name::<T>(),
        got: format!("{} ({})", type_label(&v), shown(&v)),
    })
}

/// Declares a node's parameters as a struct, once:
///
/// ```ignore
/// parameters! {
///     /// The sim's parameters.
///     pub struct SimParameters {
///         /// Real-time step rate.
///         rate_hz: f64 = 50.0, "Hz", Range::Above(0.0, 1e5), Startup;
///     }
/// }
/// ```
///
/// Each field: doc, `name: type = default, unit, range, access;`. The struct gets public fields
/// and [`Parameters`].
#[macro_export]
macro_rules! parameters {
    (
        $(#[$meta:meta])*
        pub struct $name:ident {
            $(
                $(#[doc = $doc:literal])+
                $field:ident : $ty:ty = $default:expr, $unit:literal, $range:expr, $access:ident;
            )*
        }
    ) => {
        $(#[$meta])*
        #[derive(Debug, Clone, PartialEq)]
        pub struct $name {
            $( $(#[doc = $doc])+ pub $field: $ty, )*
        }

        impl $crate::ros::params::Parameters for $name {
            fn declarations() -> Vec<$crate::ros::params::Param> {
                vec![$({
                    let default: $ty = $default;
                    $crate::ros::params::Param {
                        name: stringify!($field),
                        default: $crate::ros::params::Kind::to_value(&default),
                        unit: $unit,
                        range: $range,
                        access: $crate::ros::params::Access::$access,
                        doc: [$($doc),+].iter().map(|l| l.trim()).collect::<Vec<_>>().join(" "),
                    }
                }),*]
            }

            fn read(get: &dyn Fn(&str) -> Option<$crate::ros::params::ParamValue>) -> Result<Self, $crate::ros::params::ParamError> {
                Ok($name { $( $field: $crate::ros::params::field::<$ty>(stringify!($field), get)?, )* })
            }
        }
    };
}

#[cfg(test)]
mod tests {
    use super::*;

    crate::parameters! {
        /// A test node's parameters.
        pub struct Example {
            /// A rate.
            rate_hz: f64 = 50.0, "Hz", Range::Above(0.0, 1000.0), Startup;
            /// A count,
            /// on two lines.
            count: u32 = 3, "", Range::Between(0.0, 10.0), Settable;
            /// A mode.
            mode: String = "a".into(), "", Range::OneOf(&["a", "b"]), Startup;
            /// Follow the default with -1.
            latency: i64 = -1, "steps", Range::OrBetween(-1.0, 0.0, 5.0), Settable;
        }
    }

    #[test]
    fn declarations_carry_every_field_in_order() {
        let d = Example::declarations();
        let names: Vec<&str> = d.iter().map(|p| p.name).collect();
        assert_eq!(names, ["rate_hz", "count", "mode", "latency"]);
        assert_eq!(d[0].default, ParamValue::Double(50.0));
        assert_eq!((d[0].unit, d[0].access, d[1].access), ("Hz", Access::Startup, Access::Settable));
        assert_eq!(d[1].doc, "A count, on two lines.");
        assert_eq!((d[0].type_name(), d[0].default_text(), d[2].default_text()), ("double", "50.0".to_string(), "a".to_string()));
    }

    #[test]
    fn values_are_coerced_range_checked_or_refused_with_the_name() {
        let d = Example::declarations();
        assert_eq!(d[0].accept(ParamValue::Integer(20), true), Ok(ParamValue::Double(20.0)));
        let e = d[0].accept(ParamValue::Integer(20), false).unwrap_err().to_string();
        assert_eq!(e, "parameter rate_hz: expected a double, got an integer (20)");
        let e = d[0].accept(ParamValue::Double(0.0), true).unwrap_err().to_string();
        assert_eq!(e, "parameter rate_hz: expected > 0 and <= 1000 Hz, got 0.0");
        assert!(d[1].accept(ParamValue::Integer(11), true).unwrap_err().to_string().contains("expected 0..=10, got 11"));
        assert!(d[2].accept(ParamValue::String("c".into()), true).unwrap_err().to_string().contains("expected a or b, got \"c\""));
        assert!(d[2].accept(ParamValue::Bool(true), true).unwrap_err().to_string().contains("expected a string, got a bool"));
        assert_eq!(d[3].accept(ParamValue::Integer(-1), true), Ok(ParamValue::Integer(-1)));
        assert!(d[3].accept(ParamValue::Integer(-2), true).is_err());
    }

    #[test]
    fn the_struct_reads_back_and_a_missing_or_mistyped_value_is_an_error() {
        let values = |name: &str| match name {
            "rate_hz" => Some(ParamValue::Double(20.0)),
            "count" => Some(ParamValue::Integer(4)),
            "mode" => Some(ParamValue::String("b".into())),
            "latency" => Some(ParamValue::Integer(2)),
            _ => None,
        };
        assert_eq!(Example::read(&values).unwrap(), Example { rate_hz: 20.0, count: 4, mode: "b".into(), latency: 2 });
        let missing = |name: &str| if name == "mode" { None } else { values(name) };
        assert_eq!(Example::read(&missing).unwrap_err(), ParamError::Undeclared { name: "mode".into() });
        let mistyped = |name: &str| if name == "count" { Some(ParamValue::String("4".into())) } else { values(name) };
        assert!(Example::read(&mistyped).unwrap_err().to_string().starts_with("parameter count: expected u32"));
    }
}
