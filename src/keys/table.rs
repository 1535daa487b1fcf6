//! Declarative key tables. Each table of the scene file (a sensor kind, a shared group such as
//! the pinhole intrinsics, a mesh, the trajectory) declares its keys once, with [`key_table!`]:
//! name, unit, default, what is allowed and a one-line meaning. From that one declaration come
//! the typed struct the parser fills, the checks of unknown keys, types and ranges (errors name
//! the file, the key and what is allowed), the docs' parameter tables ([`KeyTable::markdown`])
//! and the JSON Schema of the scene file (`crate::schema`). Rules between keys (`fx` or
//! `hfov_deg`, `max_range_m` above `min_range_m`) stay in the code that parses, and say so in
//! the key's meaning.

use serde::de::DeserializeOwned;

use super::ctx::Ctx;
use crate::error::Result;

/// What values a key accepts.
#[derive(Debug, Clone, Copy)]
pub enum Allowed {
    /// A number from `lo` to `hi`; an open end excludes its bound.
    Number {
        /// Lower bound.
        lo: f64,
        /// Upper bound.
        hi: f64,
        /// Whether `lo` itself is excluded.
        lo_open: bool,
        /// Whether `hi` itself is excluded.
        hi_open: bool,
    },
    /// An integer from `lo` to `hi`.
    Integer {
        /// Lower bound.
        lo: i64,
        /// Upper bound.
        hi: i64,
    },
    /// An array of `min_len..=max_len` numbers, each from `lo` to `hi`.
    Numbers {
        /// Lower bound of each.
        lo: f64,
        /// Whether `lo` itself is excluded.
        lo_open: bool,
        /// Upper bound of each.
        hi: f64,
        /// Fewest elements.
        min_len: usize,
        /// Most elements.
        max_len: usize,
    },
    /// One of these names.
    Choice(&'static [&'static str]),
    /// `true` or `false`.
    Bool,
    /// A string the parser checks itself (a file name, a preset, a choice or a file): the text
    /// says what it may be.
    Text(&'static str),
    /// An array of `[x, y]` points (a curve), each number from `lo` to `hi`.
    Points {
        /// Lower bound of each number.
        lo: f64,
        /// Upper bound of each number.
        hi: f64,
    },
    /// A table with keys of its own.
    Table(&'static KeyTable),
    /// A table of named tables, each with the keys of its own table (`[material."Name"]`).
    Map(&'static KeyTable),
    /// Any one of these (a number or an array of three).
    AnyOf(&'static [Allowed]),
    /// An array of strings the parser checks itself (names of sensors): the text says what.
    Names(&'static str),
    /// An array of tables, each with the keys of its own table.
    Tables(&'static KeyTable),
}

/// A closed range `lo..=hi`.
pub const fn num(lo: f64, hi: f64) -> Allowed {
    Allowed::Number { lo, hi, lo_open: false, hi_open: false }
}

/// A range that excludes `lo`: `lo < v ≤ hi`.
pub const fn above(lo: f64, hi: f64) -> Allowed {
    Allowed::Number { lo, hi, lo_open: true, hi_open: false }
}

/// An open range `lo < v < hi`.
pub const fn between(lo: f64, hi: f64) -> Allowed {
    Allowed::Number { lo, hi, lo_open: true, hi_open: true }
}

/// Any finite number from `lo` up: `v ≥ lo`.
pub const fn at_least(lo: f64) -> Allowed {
    Allowed::Number { lo, hi: f64::INFINITY, lo_open: false, hi_open: true }
}

/// Any finite number above `lo`: `v > lo`.
pub const fn greater(lo: f64) -> Allowed {
    Allowed::Number { lo, hi: f64::INFINITY, lo_open: true, hi_open: true }
}

/// Any finite number.
pub const fn finite() -> Allowed {
    Allowed::Number { lo: f64::NEG_INFINITY, hi: f64::INFINITY, lo_open: true, hi_open: true }
}

/// An integer range `lo..=hi`.
pub const fn int(lo: i64, hi: i64) -> Allowed {
    Allowed::Integer { lo, hi }
}

/// `min_len..=max_len` numbers, each in `lo..=hi`.
pub const fn numbers(lo: f64, hi: f64, min_len: usize, max_len: usize) -> Allowed {
    Allowed::Numbers { lo, lo_open: false, hi, min_len, max_len }
}

/// `min_len..=max_len` numbers, each in `lo < v ≤ hi`.
pub const fn numbers_above(lo: f64, hi: f64, min_len: usize, max_len: usize) -> Allowed {
    Allowed::Numbers { lo, lo_open: true, hi, min_len, max_len }
}

/// One key of a table.
#[derive(Debug, Clone, Copy)]
pub struct Key {
    /// Its name in the scene file.
    pub name: &'static str,
    /// Its unit (`m`, `°`, `px`…; `–` for none).
    pub unit: &'static str,
    /// Its default, as the docs show it.
    pub default: &'static str,
    /// What it accepts.
    pub allowed: Allowed,
    /// What it means, and the rules it obeys with other keys.
    pub meaning: &'static str,
}

/// The keys of one table of the scene file, and the groups it embeds (their keys sit in the
/// same table).
#[derive(Debug)]
pub struct KeyTable {
    /// The table's name, for the docs.
    pub name: &'static str,
    /// Its own keys, in the docs' order.
    pub keys: &'static [Key],
    /// The groups whose keys it embeds.
    pub groups: &'static [&'static KeyTable],
}

impl KeyTable {
    /// Every key of the table, its own first, then its groups', in order.
    pub fn all(&self) -> Vec<&'static Key> {
        let mut out: Vec<&'static Key> = self.keys.iter().collect();
        for g in self.groups {
            out.extend(g.all());
        }
        out
    }

    /// The key called `name`.
    pub fn get(&self, name: &str) -> Option<&'static Key> {
        self.all().into_iter().find(|k| k.name == name)
    }

    /// Fails on the first key of `table` this table does not have, naming the keys it has.
    pub fn check_known(&self, table: &toml::Table, ctx: &Ctx) -> Result<()> {
        for name in table.keys() {
            if self.get(name).is_none() {
                let known: Vec<&str> = self.all().iter().map(|k| k.name).collect();
                return Err(ctx.err(name, format!("unknown key; expected one of {}", known.join(", "))));
            }
        }
        Ok(())
    }

    /// The table as the docs show it: one Markdown row per key, after the header.
    pub fn markdown(&self) -> String {
        let mut s = String::from("| key | unit | default | allowed | meaning |\n|---|---|---|---|---|\n");
        for k in self.all() {
            s.push_str(&format!(
                "| `{}` | {} | {} | {} | {} |\n",
                k.name,
                k.unit,
                k.default,
                allowed_text(&k.allowed).replace('|', "\\|"),
                k.meaning.replace('|', "\\|")
            ));
        }
        s
    }
}

/// A number as the docs and messages write it: plain, or with an exponent when very large or
/// very small.
pub fn number_text(v: f64) -> String {
    let a = v.abs();
    if v != 0.0 && a.is_finite() && !(1e-4..1e7).contains(&a) {
        let e = a.log10().floor() as i32;
        let m = v / 10f64.powi(e);
        let m = (m * 1e6).round() / 1e6;
        format!("{m}e{e}")
    } else {
        format!("{v}")
    }
}

/// What `allowed` accepts, in words.
pub fn allowed_text(allowed: &Allowed) -> String {
    match *allowed {
        Allowed::Number { lo, hi, lo_open, hi_open } => range_text(lo, hi, lo_open, hi_open),
        Allowed::Integer { lo, hi } => format!("{lo} to {hi}"),
        Allowed::Numbers { lo, lo_open, hi, min_len, max_len } => {
            let n = if min_len == max_len { format!("{min_len}") } else { format!("{min_len} to {max_len}") };
            if lo.is_infinite() && hi.is_infinite() {
                format!("{n} finite numbers")
            } else {
                format!("{n} numbers, each {}", range_text(lo, hi, lo_open, false))
            }
        }
        Allowed::Choice(c) => c.iter().map(|c| format!("`{c}`")).collect::<Vec<_>>().join(", "),
        Allowed::Bool => "`true`, `false`".into(),
        Allowed::Text(t) | Allowed::Names(t) => t.into(),
        Allowed::Points { lo, hi } if lo.is_infinite() && hi.is_infinite() => "`[[x, y], …]`, each finite".into(),
        Allowed::Points { lo, hi } => format!("`[[x, y], …]`, each {}", range_text(lo, hi, false, false)),
        Allowed::Table(t) => format!("a table of {} keys: {}", t.name, key_list(t)),
        Allowed::Tables(t) => format!("tables of {} keys: {}", t.name, key_list(t)),
        Allowed::Map(t) => format!("named tables of {} keys: {}", t.name, key_list(t)),
        Allowed::AnyOf(a) => a.iter().map(allowed_text).collect::<Vec<_>>().join("; or "),
    }
}

/// A finite number from `lo` to `hi` in words; an infinite bound is no bound.
fn range_text(lo: f64, hi: f64, lo_open: bool, hi_open: bool) -> String {
    let (l, h) = (number_text(lo), number_text(hi));
    match (lo.is_infinite(), hi.is_infinite(), lo_open, hi_open) {
        (true, true, _, _) => "any finite number".into(),
        (false, true, false, _) => format!("≥ {l}"),
        (false, true, true, _) => format!("> {l}"),
        (false, false, false, false) => format!("{l} to {h}"),
        (false, false, true, false) => format!("> {l} and ≤ {h}"),
        (false, false, false, true) => format!("≥ {l} and < {h}"),
        (false, false, true, true) => format!("> {l} and < {h}"),
        (true, false, _, false) => format!("≤ {h}"),
        (true, false, _, true) => format!("< {h}"),
    }
}

/// Whether `x` is finite and from `lo` to `hi` (an open end excludes its bound).
fn within(x: f64, lo: f64, hi: f64, lo_open: bool, hi_open: bool) -> bool {
    let low_ok = if lo_open { x > lo } else { x >= lo };
    let high_ok = if hi_open { x < hi } else { x <= hi };
    x.is_finite() && low_ok && high_ok
}

fn key_list(t: &KeyTable) -> String {
    t.all().iter().map(|k| format!("`{}`", k.name)).collect::<Vec<_>>().join(", ")
}

/// A value a key table reads: deserialised by serde, then checked against its [`Allowed`].
pub trait KeyValue: DeserializeOwned {
    /// The numbers to check against a range (none for strings and flags).
    fn numbers(&self) -> Vec<f64> {
        Vec::new()
    }
    /// How many elements it has, for array keys.
    fn len(&self) -> Option<usize> {
        None
    }
    /// Its text, for choice keys.
    fn text(&self) -> Option<&str> {
        None
    }
}

macro_rules! scalar_value {
    ($($t:ty),*) => {$(
        impl KeyValue for $t {
            fn numbers(&self) -> Vec<f64> {
                vec![*self as f64]
            }
        }
    )*};
}
scalar_value!(f64, f32, u32, u64, i32, i64);

impl KeyValue for bool {}

impl KeyValue for String {
    fn text(&self) -> Option<&str> {
        Some(self)
    }
}

impl KeyValue for Vec<f64> {
    fn numbers(&self) -> Vec<f64> {
        self.clone()
    }
    fn len(&self) -> Option<usize> {
        Some(Vec::len(self))
    }
}

impl<const N: usize> KeyValue for [f64; N]
where
    [f64; N]: DeserializeOwned,
{
    fn numbers(&self) -> Vec<f64> {
        self.to_vec()
    }
    fn len(&self) -> Option<usize> {
        Some(N)
    }
}

impl KeyValue for Vec<[f64; 2]> {
    fn numbers(&self) -> Vec<f64> {
        self.iter().flatten().copied().collect()
    }
}

impl KeyValue for std::path::PathBuf {}

impl KeyValue for toml::Table {}

impl KeyValue for Vec<toml::Table> {}

impl KeyValue for toml::Value {}

/// Removes from `table` the keys `keys` has (its groups' included) and returns them.
pub fn take_keys(table: &mut toml::Table, keys: &KeyTable) -> toml::Table {
    let names: Vec<String> = table.keys().filter(|k| keys.get(k).is_some()).cloned().collect();
    names.into_iter().filter_map(|n| table.remove(&n).map(|v| (n, v))).collect()
}

/// Reads key `key` of its table: the value deserialised, then checked against what the key
/// allows. Errors name the key (and an array's element by its index) and what it allows.
pub fn read_value<T: KeyValue>(key: &Key, value: toml::Value, ctx: &Ctx) -> Result<T> {
    let c = ctx.at(key.name);
    let v: T = c.parse(value)?;
    // An element of an array of numbers is named by its index (`alpha[1]`).
    let indexed = v.len().is_some();
    let out_of_range = |i: Option<usize>, x: f64| {
        let element = match i {
            Some(i) if indexed => format!("[{i}]"),
            _ => String::new(),
        };
        c.err(&element, format!("{} is out of range: allowed {}", number_text(x), allowed_text(&key.allowed)))
    };
    // The first number outside the key's range, and its index.
    let first_outside = |lo, hi, lo_open, hi_open| {
        v.numbers()
            .into_iter()
            .enumerate()
            .find(|&(_, x)| !within(x, lo, hi, lo_open, hi_open))
            .map(|(i, x)| (Some(i), x))
    };
    let outside = match key.allowed {
        Allowed::Number { lo, hi, lo_open, hi_open } => first_outside(lo, hi, lo_open, hi_open),
        Allowed::Integer { lo, hi } => first_outside(lo as f64, hi as f64, false, false),
        Allowed::Numbers { lo, lo_open, hi, min_len, max_len } => {
            let n = v.len().unwrap_or(0);
            if n < min_len || n > max_len {
                return Err(c.err("", format!("{n} values: allowed {}", allowed_text(&key.allowed))));
            }
            first_outside(lo, hi, lo_open, false)
        }
        // A curve's number is named by the key alone.
        Allowed::Points { lo, hi } => first_outside(lo, hi, false, false).map(|(_, x)| (None, x)),
        _ => None,
    };
    if let Some((i, x)) = outside {
        return Err(out_of_range(i, x));
    }
    if let (Allowed::Choice(choices), Some(t)) = (key.allowed, v.text()) {
        if !choices.contains(&t) {
            return Err(c.err("", format!("unknown value {t:?}; expected one of {}", choices.join(", "))));
        }
    }
    Ok(v)
}

/// Declares a table of keys: a struct of `Option`s, one per key, that [`read`](#) fills from a
/// scene-file table after checking unknown keys, types and ranges, and its [`KeyTable`]
/// (`TABLE`) for the docs and the schema. Embedded groups (`..field: Type;`, after the keys)
/// read their own keys from the same table.
///
/// ```ignore
/// key_table! {
///     /// The camera's keys.
///     pub struct CameraKeys("camera") {
///         width: u32, "px", "640", int(1, 16384), "image width";
///         ..pinhole: PinholeKeys;
///     }
/// }
/// ```
#[macro_export]
macro_rules! key_table {
    (
        $(#[$meta:meta])*
        pub struct $name:ident($table:expr) {
            $( $key:ident : $ty:ty, $unit:expr, $default:expr, $allowed:expr, $meaning:expr; )*
            $( .. $gname:ident : $gty:ty; )*
        }
    ) => {
        $(#[$meta])*
        #[derive(Debug, Clone, Default, PartialEq)]
        pub struct $name {
            $(
                #[doc = $meaning]
                pub $key: Option<$ty>,
            )*
            $(
                #[doc = concat!("The embedded `", stringify!($gty), "` keys.")]
                pub $gname: $gty,
            )*
        }

        impl $name {
            /// The table's keys, for the parser, the docs and the schema.
            pub const TABLE: $crate::keys::table::KeyTable = $crate::keys::table::KeyTable {
                name: $table,
                keys: &[$(
                    $crate::keys::table::Key {
                        name: stringify!($key),
                        unit: $unit,
                        default: $default,
                        allowed: $allowed,
                        meaning: $meaning,
                    },
                )*],
                groups: &[$( &<$gty>::TABLE, )*],
            };

            /// Reads the keys of `table` (and of its embedded groups), failing on an unknown
            /// key, a wrong type or a value out of range.
            #[allow(unused_mut)]
            pub fn read(mut table: toml::Table, ctx: &$crate::keys::ctx::Ctx) -> $crate::error::Result<$name> {
                Self::TABLE.check_known(&table, ctx)?;
                let own = &Self::TABLE.keys;
                let mut i = 0usize;
                $(
                    let $key = match table.remove(stringify!($key)) {
                        Some(v) => Some($crate::keys::table::read_value::<$ty>(&own[i], v, ctx)?),
                        None => None,
                    };
                    i += 1;
                )*
                let _ = (i, own);
                $(
                    let $gname = <$gty>::read($crate::keys::table::take_keys(&mut table, &<$gty>::TABLE), ctx)?;
                )*
                Ok($name { $($key,)* $($gname,)* })
            }

            /// The keys that are set, by their table names (the embedded groups' merged in):
            /// what a manifest records of a sensor, and a table [`Self::read`] reads back.
            pub fn to_json(&self) -> serde_json::Map<String, serde_json::Value> {
                #[allow(unused_mut)]
                let mut map = serde_json::Map::new();
                $(
                    if let Some(v) = &self.$key {
                        map.insert(stringify!($key).into(), serde_json::to_value(v).unwrap_or_default());
                    }
                )*
                $( map.extend(self.$gname.to_json()); )*
                map
            }
        }
    };
}
pub use key_table;
