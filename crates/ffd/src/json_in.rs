//! Reading untrusted JSON with errors that name the field (`contacts[2].normal`).

use ffkin::Vec3;
use serde_json::{Map, Value};

use crate::CliError;

/// A JSON value with the path that led to it.
#[derive(Clone)]
pub struct Field<'a> {
    /// The value.
    pub value: &'a Value,
    /// Its path from the document root, e.g. `contacts[2].normal`.
    pub path: String,
}

impl<'a> Field<'a> {
    /// The document root.
    pub fn root(value: &'a Value) -> Self {
        Field {
            value,
            path: String::new(),
        }
    }

    /// An error about this field.
    pub fn error(&self, what: impl std::fmt::Display) -> CliError {
        let name = if self.path.is_empty() {
            "the document"
        } else {
            &self.path
        };
        CliError::input(format!("{name}: {what}"))
    }

    fn child_path(&self, key: &str) -> String {
        if self.path.is_empty() {
            key.to_string()
        } else {
            format!("{}.{key}", self.path)
        }
    }

    /// The object's members.
    pub fn object(&self) -> Result<&'a Map<String, Value>, CliError> {
        self.value
            .as_object()
            .ok_or_else(|| self.error("expected an object"))
    }

    /// Paths of the members not in `known` (for a warning: a misspelt optional key would
    /// otherwise be ignored silently).
    pub fn unknown_keys(&self, known: &[&str]) -> Result<Vec<String>, CliError> {
        Ok(self
            .object()?
            .keys()
            .filter(|k| !known.contains(&k.as_str()))
            .map(|k| self.child_path(k))
            .collect())
    }

    /// Member `key`, if present and not null.
    pub fn get(&self, key: &str) -> Result<Option<Field<'a>>, CliError> {
        Ok(self
            .object()?
            .get(key)
            .filter(|v| !v.is_null())
            .map(|value| Field {
                value,
                path: self.child_path(key),
            }))
    }

    /// Member `key`, required.
    pub fn require(&self, key: &str) -> Result<Field<'a>, CliError> {
        self.get(key)?
            .ok_or_else(|| CliError::input(format!("{}: is missing", self.child_path(key))))
    }

    /// A finite number.
    pub fn number(&self) -> Result<f64, CliError> {
        let v = self
            .value
            .as_f64()
            .ok_or_else(|| self.error(format!("expected a number, got {}", self.value)))?;
        if v.is_finite() {
            Ok(v)
        } else {
            Err(self.error("is not finite"))
        }
    }

    /// A non-negative integer.
    pub fn count(&self) -> Result<usize, CliError> {
        self.value
            .as_u64()
            .and_then(|v| usize::try_from(v).ok())
            .ok_or_else(|| {
                self.error(format!(
                    "expected a non-negative integer, got {}",
                    self.value
                ))
            })
    }

    /// An array of `N` finite numbers.
    pub fn numbers<const N: usize>(&self) -> Result<[f64; N], CliError> {
        let items = self.elements()?;
        if items.len() != N {
            return Err(self.error(format!("has {} entries, expected {N}", items.len())));
        }
        let mut out = [0.0; N];
        for (slot, item) in out.iter_mut().zip(&items) {
            *slot = item.number()?;
        }
        Ok(out)
    }

    /// A 3-vector.
    pub fn vec3(&self) -> Result<Vec3, CliError> {
        Ok(Vec3::from(self.numbers::<3>()?))
    }

    /// The elements of an array, each with its indexed path.
    pub fn elements(&self) -> Result<Vec<Field<'a>>, CliError> {
        let a = self
            .value
            .as_array()
            .ok_or_else(|| self.error(format!("expected an array, got {}", self.value)))?;
        Ok(a.iter()
            .enumerate()
            .map(|(i, value)| Field {
                value,
                path: format!("{}[{i}]", self.path),
            })
            .collect())
    }
}
