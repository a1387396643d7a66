//! Fitted fields on disk (`field.safetensors`): the network's layers as safetensors
//! tensors (`layer{l}.weight`, outputs x inputs, and `layer{l}.bias`, float32), written and
//! read with candle-core, and the header metadata that makes the file self-describing: the
//! format and its version, the architecture, the normalization of the cloud the field was
//! fitted in, and where the field came from. A later fit can start from it
//! (`lgsf fit --init-from`, a job's `init_from`).

use crate::network::{layer_shapes, Architecture, Mlp};
use crate::FitConfig;
use candle_core::{Device, Tensor};
use lgsf_geom::Normalization;
use std::collections::{BTreeMap, HashMap};
use std::path::Path;

/// File name of a fit's stored field among its results.
pub const FIELD_FILE: &str = "field.safetensors";
/// The `format` metadata of a stored field.
pub const FIELD_FORMAT: &str = "lgsf-field";
/// The version of the layout written here; files of other versions are refused.
pub const FIELD_VERSION: u32 = 1;
/// The `kind` metadata of a learned initialization (`lgsf meta-train`): a field for every
/// cloud, each fitted in its own frame (its `normalization` is the identity and unused).
pub const LEARNED_INIT_KIND: &str = "meta-init";

/// Why a stored field cannot be used.
#[derive(Debug, thiserror::Error)]
pub enum FieldError {
    /// Not a safetensors file, or one whose tensors are missing, mistyped or not finite.
    #[error("not a usable lgsf field file: {0}")]
    Corrupt(String),
    /// A field file of another layout version.
    #[error("field file version {found} is not supported (this build reads version {FIELD_VERSION})")]
    Version {
        /// The version the file says it has.
        found: String,
    },
    /// A cloud that does not lie where the field's cloud lay.
    #[error("the cloud does not lie where the field's cloud lay (its centre is {offset:.2} of the field's extent away, its size {ratio:.2} times the field's; at most 0.25 and 2/3 to 3/2)")]
    Frame {
        /// Largest centre offset along an axis, in units of the field's extent.
        offset: f64,
        /// The cloud's extent over the field's.
        ratio: f64,
    },
    /// The field could not be encoded.
    #[error("encoding the field: {0}")]
    Encode(String),
    /// A field of another network shape than the fit's configuration.
    #[error("the field is {found}, but the configuration asks for {expected}")]
    Architecture {
        /// The stored field's shape.
        found: String,
        /// The configuration's shape.
        expected: String,
    },
    /// Reading the file failed.
    #[error("reading {path}: {error}")]
    Io {
        /// The file.
        path: String,
        /// What went wrong.
        error: std::io::Error,
    },
}

/// A field read back from a file.
#[derive(Debug, Clone, PartialEq)]
pub struct StoredField {
    /// The network.
    pub net: Mlp,
    /// The normalization of the cloud it was fitted in: its unit coordinates are the
    /// network's inputs.
    pub normalization: Normalization,
    /// Where it came from (`source`, `created_by`, ...), as written.
    pub provenance: BTreeMap<String, String>,
}

fn describe(arch: Architecture) -> String {
    format!("{}x{} with the skip before layer {}", arch.hidden, arch.width, arch.skip)
}

impl StoredField {
    /// Whether this is a learned initialization ([`LEARNED_INIT_KIND`]) rather than the
    /// field of one cloud.
    pub fn is_learned_init(&self) -> bool {
        self.provenance.get("kind").is_some_and(|k| k == LEARNED_INIT_KIND)
    }

    /// Checks that the field has the network shape `config` asks for.
    pub fn check_architecture(&self, config: &FitConfig) -> Result<(), FieldError> {
        let expected = config.architecture();
        let found = self.net.architecture();
        let whole = Mlp::from_params(found, self.net.params.clone()).is_some();
        if found == expected && whole {
            Ok(())
        } else {
            Err(FieldError::Architecture { found: describe(found), expected: describe(expected) })
        }
    }

    /// Checks that a cloud of these `positions` lies where the field's cloud lay
    /// ([`StoredField::frame_for`]).
    pub fn check_cloud(&self, positions: &[[f64; 3]]) -> Result<(), FieldError> {
        self.frame_for(&Normalization::from_points(positions)).map(|_| ())
    }

    /// The frame a cloud is fitted in when it starts from this field: the field's, when the
    /// cloud (normalized by itself as `own`) lies where the field's cloud lay: its centre
    /// within a quarter of the field's extent along each axis, its extent 2/3 to 3/2 times
    /// the field's.
    pub fn frame_for(&self, own: &Normalization) -> Result<Normalization, FieldError> {
        let field = self.normalization;
        let offset = (0..3).map(|a| (own.center[a] - field.center[a]).abs()).fold(0.0, f64::max) / field.scale;
        let ratio = own.scale / field.scale;
        if offset <= 0.25 && (2.0 / 3.0..=1.5).contains(&ratio) {
            Ok(field)
        } else {
            Err(FieldError::Frame { offset, ratio })
        }
    }
}

/// The safetensors bytes of `net`, fitted in `normalization`, with `provenance` in the
/// header metadata next to the format, version and architecture.
pub fn field_to_bytes(net: &Mlp, normalization: &Normalization, provenance: &BTreeMap<String, String>) -> Result<Vec<u8>, FieldError> {
    let corrupt = |e: &dyn std::fmt::Display| FieldError::Encode(e.to_string());
    let mut tensors = HashMap::new();
    for (l, (outputs, inputs)) in net.layer_shapes().into_iter().enumerate() {
        let (weights, bias) = net.layer_params(l);
        tensors.insert(format!("layer{l}.weight"), Tensor::from_slice(weights, (outputs, inputs), &Device::Cpu).map_err(|e| corrupt(&e))?);
        tensors.insert(format!("layer{l}.bias"), Tensor::from_slice(bias, outputs, &Device::Cpu).map_err(|e| corrupt(&e))?);
    }
    let arch = net.architecture();
    let mut metadata: HashMap<String, String> = provenance.iter().map(|(k, v)| (k.clone(), v.clone())).collect();
    for (key, value) in [
        ("format", FIELD_FORMAT.to_owned()),
        ("version", FIELD_VERSION.to_string()),
        ("hidden_layers", arch.hidden.to_string()),
        ("hidden_width", arch.width.to_string()),
        ("skip_layer", arch.skip.to_string()),
        ("normalization", serde_json::to_string(normalization).map_err(|e| corrupt(&e))?),
    ] {
        metadata.insert(key.to_owned(), value);
    }
    safetensors::tensor::serialize(&tensors, Some(metadata)).map_err(|e| corrupt(&e))
}

/// Reads a field from safetensors bytes, checking the format, the version, that the tensors
/// fit the stated architecture and that every value is finite.
pub fn field_from_bytes(bytes: &[u8]) -> Result<StoredField, FieldError> {
    let corrupt = |what: String| FieldError::Corrupt(what);
    let (_, header) = safetensors::SafeTensors::read_metadata(bytes).map_err(|e| corrupt(format!("unreadable safetensors header ({e})")))?;
    let mut metadata: BTreeMap<String, String> = header.metadata().clone().unwrap_or_default().into_iter().collect();
    let mut take = |key: &str| metadata.remove(key).ok_or_else(|| corrupt(format!("the metadata has no `{key}`")));
    let format = take("format")?;
    if format != FIELD_FORMAT {
        return Err(corrupt(format!("its format is `{format}`, not `{FIELD_FORMAT}`")));
    }
    let version = take("version")?;
    if version != FIELD_VERSION.to_string() {
        return Err(FieldError::Version { found: version });
    }
    let mut number = |key: &str| -> Result<usize, FieldError> {
        let text = take(key)?;
        text.parse().map_err(|_| corrupt(format!("`{key}` is `{text}`, not a count")))
    };
    let arch = Architecture { hidden: number("hidden_layers")?, width: number("hidden_width")?, skip: number("skip_layer")? };
    let shape_ok = (1..=32).contains(&arch.hidden) && (8..=2048).contains(&arch.width) && arch.skip < arch.hidden;
    if !shape_ok {
        return Err(corrupt(format!("the architecture {} is out of range", describe(arch))));
    }
    let normalization: Normalization = serde_json::from_str(&take("normalization")?).map_err(|e| corrupt(format!("bad `normalization` ({e})")))?;
    if !(normalization.scale > 0.0 && normalization.scale.is_finite() && normalization.center.iter().all(|c| c.is_finite())) {
        return Err(corrupt("the normalization is not finite and positive".into()));
    }
    let shapes = layer_shapes(arch);
    let count: usize = shapes.iter().map(|(o, i)| o * i + o).sum();
    // nothing is allocated for an architecture the bytes cannot hold
    if count.saturating_mul(4) > bytes.len() {
        return Err(corrupt(format!("the architecture {} needs {count} floats, more than the file holds", describe(arch))));
    }
    let tensors = candle_core::safetensors::load_buffer(bytes, &Device::Cpu).map_err(|e| corrupt(format!("unreadable tensors ({e})")))?;
    let mut params = Vec::with_capacity(count);
    for (l, &(outputs, inputs)) in shapes.iter().enumerate() {
        for (name, dims) in [(format!("layer{l}.weight"), vec![outputs, inputs]), (format!("layer{l}.bias"), vec![outputs])] {
            let tensor = tensors.get(&name).ok_or_else(|| corrupt(format!("tensor `{name}` is missing")))?;
            if tensor.dims() != dims.as_slice() {
                return Err(corrupt(format!("tensor `{name}` is {:?}, the architecture needs {dims:?}", tensor.dims())));
            }
            let values = tensor.flatten_all().and_then(|t| t.to_vec1::<f32>()).map_err(|e| corrupt(format!("tensor `{name}`: {e}")))?;
            if !values.iter().all(|v| v.is_finite()) {
                return Err(corrupt(format!("tensor `{name}` holds values that are not finite")));
            }
            params.extend(values);
        }
    }
    if tensors.len() != 2 * shapes.len() {
        return Err(corrupt(format!("{} tensors where the architecture has {}", tensors.len(), 2 * shapes.len())));
    }
    let net = Mlp::from_params(arch, params).expect("every layer was checked");
    Ok(StoredField { net, normalization, provenance: metadata })
}

/// Reads the field file at `path` ([`field_from_bytes`]).
pub fn read_field(path: &Path) -> Result<StoredField, FieldError> {
    let bytes = std::fs::read(path).map_err(|error| FieldError::Io { path: path.display().to_string(), error })?;
    field_from_bytes(&bytes)
}

#[cfg(test)]
mod tests {
    use super::*;
    use rand::SeedableRng;
    use rand_chacha::ChaCha8Rng;

    fn field() -> (Mlp, Normalization, BTreeMap<String, String>) {
        let net = Mlp::new(Architecture { hidden: 4, width: 16, skip: 2 }, 0.9, &mut ChaCha8Rng::seed_from_u64(5));
        let norm = Normalization { center: [1e6, -2.5, 3.0], scale: 12.5 };
        let provenance = BTreeMap::from([("source".to_owned(), "job 42".to_owned())]);
        (net, norm, provenance)
    }

    /// The header JSON of `bytes` and the tensor data after it.
    fn split(bytes: &[u8]) -> (serde_json::Value, Vec<u8>) {
        let n = u64::from_le_bytes(bytes[..8].try_into().unwrap()) as usize;
        (serde_json::from_slice(&bytes[8..8 + n]).unwrap(), bytes[8 + n..].to_vec())
    }

    fn join(header: &serde_json::Value, data: &[u8]) -> Vec<u8> {
        let mut text = serde_json::to_vec(header).unwrap();
        while text.len() % 8 != 0 {
            text.push(b' ');
        }
        let mut out = (text.len() as u64).to_le_bytes().to_vec();
        out.extend(text);
        out.extend(data);
        out
    }

    #[test]
    fn a_field_round_trips_bit_for_bit() {
        let (net, norm, provenance) = field();
        let bytes = field_to_bytes(&net, &norm, &provenance).unwrap();
        let back = field_from_bytes(&bytes).unwrap();
        assert_eq!(back.net, net);
        assert_eq!(back.normalization, norm);
        assert_eq!(back.provenance, provenance);
        // the tensors are what any safetensors reader sees: layer 1's weights are 13 x 16
        // (the skip layer's input is concatenated with x)
        let (header, _) = split(&bytes);
        assert_eq!(header["layer1.weight"]["shape"], serde_json::json!([13, 16]));
        assert_eq!(header["layer1.weight"]["dtype"], "F32");
        assert_eq!(header["__metadata__"]["format"], FIELD_FORMAT);
    }

    #[test]
    fn the_architecture_must_match_the_configuration() {
        let (net, norm, provenance) = field();
        let back = field_from_bytes(&field_to_bytes(&net, &norm, &provenance).unwrap()).unwrap();
        let config = FitConfig { hidden_layers: 4, hidden_width: 16, skip_layer: 2, ..FitConfig::preset(crate::Preset::Tiny) };
        back.check_architecture(&config).unwrap();
        let err = back.check_architecture(&FitConfig::preset(crate::Preset::Default)).unwrap_err().to_string();
        assert!(err.contains("4x16") && err.contains("8x128"), "{err}");
    }

    #[test]
    fn a_cloud_is_fitted_in_the_fields_frame_when_it_lies_there() {
        let (net, norm, _) = field();
        let stored = StoredField { net, normalization: norm, provenance: BTreeMap::new() };
        let near = Normalization { center: [1e6 + 2.0, -2.5, 3.0], scale: 13.0 };
        assert_eq!(stored.frame_for(&near).unwrap(), norm);
        let moved = Normalization { center: [1e6 + 4.0, -2.5, 3.0], scale: 12.5 };
        assert!(stored.frame_for(&moved).unwrap_err().to_string().contains("0.32 of the field's extent"));
        let small = Normalization { center: norm.center, scale: 5.0 };
        assert!(stored.frame_for(&small).unwrap_err().to_string().contains("0.40 times"));
    }

    #[test]
    fn broken_and_foreign_files_are_refused_with_what_is_wrong() {
        let (net, norm, provenance) = field();
        let good = field_to_bytes(&net, &norm, &provenance).unwrap();
        let (header, data) = split(&good);
        let refusal = |bytes: &[u8]| field_from_bytes(bytes).unwrap_err().to_string();
        // truncated, empty, random bytes
        assert!(refusal(&good[..good.len() - 10]).contains("not a usable"), "{}", refusal(&good[..good.len() - 10]));
        assert!(refusal(&[]).contains("header"));
        assert!(refusal(&[7u8; 64]).contains("header"));
        // another version, another format, no metadata
        let mut other = header.clone();
        other["__metadata__"]["version"] = "2".into();
        assert!(refusal(&join(&other, &data)).contains("version 2 is not supported"));
        let mut foreign = header.clone();
        foreign["__metadata__"]["format"] = "pytorch".into();
        assert!(refusal(&join(&foreign, &data)).contains("`pytorch`"));
        let mut bare = header.clone();
        bare.as_object_mut().unwrap().remove("__metadata__");
        assert!(refusal(&join(&bare, &data)).contains("no `format`"));
        // a stated architecture the tensors do not have
        let mut narrower = header.clone();
        narrower["__metadata__"]["hidden_width"] = "8".into();
        assert!(refusal(&join(&narrower, &data)).contains("the architecture needs"), "{}", refusal(&join(&narrower, &data)));
        // a missing tensor, and one too many
        let metadata: HashMap<String, String> = serde_json::from_value(header["__metadata__"].clone()).unwrap();
        let mut tensors = candle_core::safetensors::load_buffer(&good, &Device::Cpu).unwrap();
        let bias = tensors.remove("layer4.bias").unwrap();
        let missing = safetensors::tensor::serialize(&tensors, Some(metadata.clone())).unwrap();
        assert!(refusal(&missing).contains("`layer4.bias` is missing"), "{}", refusal(&missing));
        tensors.insert("layer4.bias".into(), bias.clone());
        tensors.insert("extra".into(), bias);
        let extra = safetensors::tensor::serialize(&tensors, Some(metadata)).unwrap();
        assert!(refusal(&extra).contains("11 tensors where the architecture has 10"), "{}", refusal(&extra));
        // a weight that is not finite
        let mut poisoned = data.clone();
        let offset = header["layer0.weight"]["data_offsets"][0].as_u64().unwrap() as usize;
        poisoned[offset..offset + 4].copy_from_slice(&f32::NAN.to_le_bytes());
        assert!(refusal(&join(&header, &poisoned)).contains("not finite"));
        // an architecture far larger than the file, refused before anything is allocated
        let mut huge = header.clone();
        huge["__metadata__"]["hidden_layers"] = "32".into();
        huge["__metadata__"]["hidden_width"] = "2048".into();
        assert!(refusal(&join(&huge, &data)).contains("more than the file holds"), "{}", refusal(&join(&huge, &data)));
        // a file that does not exist
        let err = read_field(Path::new("/nonexistent/field.safetensors")).unwrap_err().to_string();
        assert!(err.contains("/nonexistent/field.safetensors"), "{err}");
    }
}
