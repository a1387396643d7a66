//! Every `FitConfig` field as a `--kebab-case` flag, generated from the struct itself so the
//! flags can never drift from the configuration, plus `--preset`.

use clap::{Arg, ArgMatches, Command};
use lgsf_fit::{FitConfig, Preset};
use serde_json::{Map, Value};

/// The fit configuration as given on the command line: a preset and field overrides.
#[derive(Debug, Clone, Default)]
pub struct ConfigFlags {
    params: Map<String, Value>,
}

/// Field names with their value as JSON in the paper preset (which fixes their type).
fn fields() -> Vec<(String, Value)> {
    match serde_json::to_value(FitConfig::paper()).expect("config serializes") {
        Value::Object(map) => map.into_iter().collect(),
        _ => unreachable!("FitConfig serializes to an object"),
    }
}

fn flag_name(field: &str) -> String {
    field.replace('_', "-")
}

impl ConfigFlags {
    /// Resolves the preset and overrides into a validated configuration.
    pub fn resolve(&self) -> anyhow::Result<FitConfig> {
        Ok(FitConfig::from_params(&Value::Object(self.params.clone()))?)
    }

    /// Sets one override (used for defaults a command imposes, such as tasks).
    pub fn set_default(&mut self, key: &str, value: Value) {
        self.params.entry(key.to_owned()).or_insert(value);
    }
}

impl clap::FromArgMatches for ConfigFlags {
    fn from_arg_matches(matches: &ArgMatches) -> Result<Self, clap::Error> {
        let mut flags = Self::default();
        flags.update_from_arg_matches(matches)?;
        Ok(flags)
    }

    fn update_from_arg_matches(&mut self, matches: &ArgMatches) -> Result<(), clap::Error> {
        if let Some(preset) = matches.get_one::<String>("preset") {
            self.params.insert("preset".into(), Value::String(preset.clone()));
        }
        for (field, example) in fields() {
            let Some(raw) = matches.get_one::<String>(&field) else { continue };
            let value = match example {
                Value::Array(_) => Value::Array(raw.split(',').map(|s| Value::String(s.trim().to_owned())).collect()),
                Value::String(_) => Value::String(raw.clone()),
                _ => serde_json::from_str(raw).map_err(|_| {
                    clap::Error::raw(clap::error::ErrorKind::InvalidValue, format!("--{}: `{raw}` is not a valid value\n", flag_name(&field)))
                })?,
            };
            self.params.insert(field, value);
        }
        Ok(())
    }
}

impl clap::Args for ConfigFlags {
    fn augment_args(cmd: Command) -> Command {
        let defaults = FitConfig::preset(Preset::Default);
        let defaults = serde_json::to_value(&defaults).expect("config serializes");
        let mut cmd = cmd.arg(
            Arg::new("preset")
                .long("preset")
                .value_name("NAME")
                .help("Hyperparameter preset: paper, default, fast or tiny (see BENCHMARKS.md)")
                .help_heading("Fit configuration"),
        );
        for (field, _) in fields() {
            let shown = match &defaults[&field] {
                Value::Array(items) => items.iter().filter_map(Value::as_str).collect::<Vec<_>>().join(","),
                // f32 fields arrive widened to f64: show the short form (0.9, not 0.8999999761581421)
                Value::Number(n) if n.is_f64() => {
                    let v = n.as_f64().unwrap_or_default();
                    if (v as f32) as f64 == v { (v as f32).to_string() } else { v.to_string() }
                }
                other => other.to_string(),
            };
            cmd = cmd.arg(
                Arg::new(field.clone())
                    .long(flag_name(&field))
                    .value_name("VALUE")
                    .help(format!("FitConfig.{field} (default preset: {shown})"))
                    .help_heading("Fit configuration"),
            );
        }
        cmd
    }

    fn augment_args_for_update(cmd: Command) -> Command {
        Self::augment_args(cmd)
    }
}
