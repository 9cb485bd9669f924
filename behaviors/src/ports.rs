//! Typed ports: what a node declares, how an XML attribute binds to it, and the value types.

use std::any::Any;
use std::fmt;

/// Which way data flows through a port.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Direction {
    /// The node reads it.
    Input,
    /// The node writes it (the XML must bind it to a `{key}`).
    Output,
    /// Both.
    InOut,
}

impl Direction {
    /// The element name TreeNodesModel uses for this direction.
    pub fn model_tag(self) -> &'static str {
        match self {
            Direction::Input => "input_port",
            Direction::Output => "output_port",
            Direction::InOut => "inout_port",
        }
    }
}

/// A type that can travel through ports: parsed from XML literals (BT.CPP's `convertFromString`
/// conventions: numbers as written, lists separated by `;`) and stored on the blackboard.
pub trait PortValue: Clone + Send + 'static {
    /// The type's name in TreeNodesModel and in error messages.
    const TYPE: &'static str;
    /// Parses a literal.
    fn parse(text: &str) -> Result<Self, String>;
}

macro_rules! port_value_from_str {
    ($($t:ty => $name:literal),*) => {$(
        impl PortValue for $t {
            const TYPE: &'static str = $name;
            fn parse(text: &str) -> Result<Self, String> {
                text.trim().parse::<$t>().map_err(|e| format!("`{text}` is not a valid {}: {e}", $name))
            }
        }
    )*};
}
port_value_from_str!(i64 => "int", u64 => "unsigned int", f64 => "double", bool => "bool");

impl PortValue for String {
    const TYPE: &'static str = "std::string";
    fn parse(text: &str) -> Result<Self, String> {
        Ok(text.to_string())
    }
}

impl PortValue for Vec<f64> {
    const TYPE: &'static str = "std::vector<double>";
    fn parse(text: &str) -> Result<Self, String> {
        text.split(';').map(f64::parse).collect()
    }
}

/// A parsed literal, type-erased.
pub(crate) type AnyValue = Box<dyn Any + Send>;

/// A port a node declares.
#[derive(Clone)]
pub struct PortSpec {
    /// Attribute name in the XML.
    pub name: &'static str,
    /// Data direction.
    pub direction: Direction,
    /// Type name ([`PortValue::TYPE`]).
    pub type_name: &'static str,
    /// Value used when the XML leaves the port out; `None` makes the port required.
    pub default: Option<&'static str>,
    /// One line for TreeNodesModel.
    pub description: &'static str,
    pub(crate) parse: fn(&str) -> Result<AnyValue, String>,
}

fn parse_erased<T: PortValue>(text: &str) -> Result<AnyValue, String> {
    T::parse(text).map(|v| Box::new(v) as AnyValue)
}

impl PortSpec {
    fn new<T: PortValue>(name: &'static str, direction: Direction, description: &'static str) -> Self {
        Self { name, direction, type_name: T::TYPE, default: None, description, parse: parse_erased::<T> }
    }

    /// An input port of type `T`.
    pub fn input<T: PortValue>(name: &'static str, description: &'static str) -> Self {
        Self::new::<T>(name, Direction::Input, description)
    }

    /// An output port of type `T`.
    pub fn output<T: PortValue>(name: &'static str, description: &'static str) -> Self {
        Self::new::<T>(name, Direction::Output, description)
    }

    /// A port read and written.
    pub fn inout<T: PortValue>(name: &'static str, description: &'static str) -> Self {
        Self::new::<T>(name, Direction::InOut, description)
    }

    /// Makes the port optional with this default (a literal or a `{key}`).
    pub fn with_default(mut self, default: &'static str) -> Self {
        self.default = Some(default);
        self
    }
}

impl fmt::Debug for PortSpec {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        write!(f, "{:?} {} {}", self.direction, self.type_name, self.name)
    }
}

/// How one port of one node instance is bound.
pub(crate) enum Binding {
    /// A literal, parsed at load.
    Literal(AnyValue),
    /// A blackboard entry.
    Key(String),
}

/// The `key` of an attribute written `{key}`, if it is one.
pub(crate) fn blackboard_key(text: &str) -> Option<&str> {
    let t = text.trim();
    t.strip_prefix('{').and_then(|r| r.strip_suffix('}')).map(str::trim)
}

/// Why a port could not be read or written while ticking.
#[derive(Debug, Clone, PartialEq)]
pub enum PortError {
    /// The node has no port of that name (a bug in the leaf).
    Undeclared(String),
    /// The blackboard entry has never been written.
    Unset {
        /// The port.
        port: String,
        /// The entry it points at.
        key: String,
    },
    /// The value has another type, or a text entry does not parse.
    Type {
        /// The port.
        port: String,
        /// What is wrong.
        message: String,
    },
    /// An output bound to a literal cannot be written.
    NotWritable(String),
}

impl fmt::Display for PortError {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        match self {
            PortError::Undeclared(p) => write!(f, "port `{p}` is not declared"),
            PortError::Unset { port, key } => write!(f, "port `{port}`: blackboard entry `{key}` is not set"),
            PortError::Type { port, message } => write!(f, "port `{port}`: {message}"),
            PortError::NotWritable(p) => write!(f, "port `{p}` is bound to a literal, not a blackboard entry"),
        }
    }
}

impl std::error::Error for PortError {}
