//! The `FeatureVector`: named values with units in a stable order.

use std::sync::Arc;

use serde::ser::SerializeSeq;
use serde::{Deserialize, Serialize};

/// Names and units of a feature vector, fixed when an extractor is built: every vector
/// of one extractor has the same features in the same order.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct FeatureSchema {
    /// Feature names (`rms`, `kurtosis`, `env_bpfo_h1_db`, …).
    pub names: Vec<String>,
    /// Unit of each feature (`g`, `1`, `Hz`, `dB`, `g^2`, …).
    pub units: Vec<String>,
}

impl FeatureSchema {
    /// Position of `name`, if present.
    pub fn index_of(&self, name: &str) -> Option<usize> {
        self.names.iter().position(|n| n == name)
    }

    /// Number of features.
    pub fn len(&self) -> usize {
        self.names.len()
    }

    /// True for a schema without features.
    pub fn is_empty(&self) -> bool {
        self.names.is_empty()
    }
}

/// One feature as it appears in JSON: `{"name", "value", "unit"}`; `value` is `null`
/// when the feature is undefined for the record (a harmonic above the spectrum's range).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct Feature {
    /// Name.
    pub name: String,
    /// Value, in `unit`; `None` if undefined.
    pub value: Option<f64>,
    /// Unit.
    pub unit: String,
}

/// Values of the features of one window, in the order of their shared [`FeatureSchema`].
///
/// Serialized as a list of [`Feature`]s; undefined values are NaN in memory and `null`
/// in JSON.
#[derive(Debug, Clone, PartialEq)]
pub struct FeatureVector {
    schema: Arc<FeatureSchema>,
    values: Vec<f64>,
}

impl FeatureVector {
    /// A vector of the schema's length with every value undefined (NaN).
    pub fn new(schema: Arc<FeatureSchema>) -> Self {
        let values = vec![f64::NAN; schema.len()];
        FeatureVector { schema, values }
    }

    /// The schema (names and units).
    pub fn schema(&self) -> &Arc<FeatureSchema> {
        &self.schema
    }

    /// The values, in schema order (NaN where undefined).
    pub fn values(&self) -> &[f64] {
        &self.values
    }

    /// Mutable values, in schema order.
    pub fn values_mut(&mut self) -> &mut [f64] {
        &mut self.values
    }

    /// The value of `name`, `None` if there is no such feature or it is undefined.
    pub fn get(&self, name: &str) -> Option<f64> {
        self.schema
            .index_of(name)
            .map(|i| self.values[i])
            .filter(|v| v.is_finite())
    }

    /// The unit of `name`.
    pub fn unit(&self, name: &str) -> Option<&str> {
        self.schema
            .index_of(name)
            .map(|i| self.schema.units[i].as_str())
    }

    /// Name, value (undefined as `None`) and unit of every feature, in order.
    pub fn iter(&self) -> impl Iterator<Item = (&str, Option<f64>, &str)> {
        self.schema
            .names
            .iter()
            .zip(&self.values)
            .zip(&self.schema.units)
            .map(|((n, &v), u)| (n.as_str(), v.is_finite().then_some(v), u.as_str()))
    }

    /// The features as owned [`Feature`]s.
    pub fn to_features(&self) -> Vec<Feature> {
        self.iter()
            .map(|(n, v, u)| Feature {
                name: n.to_string(),
                value: v,
                unit: u.to_string(),
            })
            .collect()
    }

    /// Rebuild a vector from a list of features (the inverse of serialization).
    pub fn from_features(features: &[Feature]) -> Self {
        let schema = FeatureSchema {
            names: features.iter().map(|f| f.name.clone()).collect(),
            units: features.iter().map(|f| f.unit.clone()).collect(),
        };
        FeatureVector {
            schema: Arc::new(schema),
            values: features
                .iter()
                .map(|f| f.value.unwrap_or(f64::NAN))
                .collect(),
        }
    }
}

impl Serialize for FeatureVector {
    fn serialize<S: serde::Serializer>(&self, s: S) -> Result<S::Ok, S::Error> {
        let mut seq = s.serialize_seq(Some(self.values.len()))?;
        for (name, value, unit) in self.iter() {
            seq.serialize_element(&FeatureRef { name, value, unit })?;
        }
        seq.end()
    }
}

#[derive(Serialize)]
struct FeatureRef<'a> {
    name: &'a str,
    value: Option<f64>,
    unit: &'a str,
}

impl<'de> Deserialize<'de> for FeatureVector {
    fn deserialize<D: serde::Deserializer<'de>>(d: D) -> Result<Self, D::Error> {
        let features = Vec::<Feature>::deserialize(d)?;
        Ok(FeatureVector::from_features(&features))
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn round_trips_through_json_with_undefined_values() {
        let schema = Arc::new(FeatureSchema {
            names: vec!["rms".into(), "env_bpfo_h1_db".into()],
            units: vec!["g".into(), "dB".into()],
        });
        let mut v = FeatureVector::new(schema);
        v.values_mut()[0] = 0.25;
        let j = serde_json::to_string(&v).unwrap();
        assert_eq!(
            j,
            r#"[{"name":"rms","value":0.25,"unit":"g"},{"name":"env_bpfo_h1_db","value":null,"unit":"dB"}]"#
        );
        let back: FeatureVector = serde_json::from_str(&j).unwrap();
        assert_eq!(back.get("rms"), Some(0.25));
        assert_eq!(back.get("env_bpfo_h1_db"), None);
        assert_eq!(back.unit("env_bpfo_h1_db"), Some("dB"));
    }
}
