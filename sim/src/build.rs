//! Building a running plant from its configuration: [`PlantConfig::build`] and
//! [`PlantConfig::build_with_model`]. Here rather than in `config`, which the plants themselves
//! read, so that the configuration does not depend on the plants it configures.

use crate::arx_plant::ArxPlant;
use crate::config::{ConfigError, PlantConfig, PlantKind};
use crate::linear::LinearPlant;
use crate::params::RigParams;
use crate::plant::SimPlant;
use crate::rapier::RapierPlant;
use controller::arx::ArxModel;

impl PlantConfig {
    /// Builds the plant, reading the ARX model (a file, or a built-in name) when kind = "arx".
    pub fn build(&self, params: &RigParams) -> Result<Box<dyn SimPlant>, ConfigError> {
        let model = match (&self.kind, &self.arx_model) {
            (PlantKind::Arx, Some(path)) => {
                Some(crate::scenario::files::load_model_arg(&path.to_string_lossy())?.0)
            }
            (PlantKind::Arx, None) => {
                return Err(ConfigError::Inconsistent(
                    "kind = \"arx\" needs arx_model = \"<model file>\"".into(),
                ));
            }
            _ => None,
        };
        self.build_with_model(params, model)
    }

    /// Builds the plant with an ARX model held in memory (kind = "arx"; ignored otherwise).
    pub fn build_with_model(
        &self,
        params: &RigParams,
        model: Option<ArxModel>,
    ) -> Result<Box<dyn SimPlant>, ConfigError> {
        let mut cfg = self.clone();
        if cfg.kind == PlantKind::Arx {
            cfg.arx_model = None;
        }
        cfg.validate()?;
        Ok(match self.kind {
            PlantKind::Rapier => Box::new(RapierPlant::new(params, &cfg)?),
            PlantKind::Linear => Box::new(LinearPlant::new(params, &cfg)?),
            PlantKind::Arx => {
                let model = model.ok_or_else(|| {
                    ConfigError::Inconsistent("kind = \"arx\" needs a model".into())
                })?;
                Box::new(ArxPlant::new(model, params, &cfg)?)
            }
        })
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn an_arx_plant_needs_a_model() {
        let c = PlantConfig::new(PlantKind::Arx);
        let p = RigParams::paper().unwrap();
        assert!(c.build(&p).is_err());
        let e = c.build_with_model(&p, None).err().map(|e| e.to_string());
        assert!(e.is_some_and(|e| e.contains("needs a model")));
    }
}
