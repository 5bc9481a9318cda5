//! Test fixture, not a product: `fmi2DoStep` panics when input `u` is negative, so
//! the importer tests can check that a panic in a release cdylib (linked with the
//! static unwinder, see `fmi2::export_fmi2!`) becomes `fmi2Fatal` and never
//! unwinds into the host.

use fmi2::{DefaultExperiment, Log, Model, ModelInfo, Variable};

pub struct Fixture {
    u: f64,
    y: f64,
}

impl Model for Fixture {
    const INFO: ModelInfo = ModelInfo {
        model_identifier: "panic_fixture",
        model_name: "panic_fixture",
        description: "panics in fmi2DoStep when u < 0",
        version: "0",
        default_experiment: DefaultExperiment {
            start_time: 0.0,
            stop_time: 1.0,
            step_size: 0.1,
        },
    };

    fn variables() -> Vec<Variable<Self>> {
        vec![
            Variable::real("u", |m: &mut Self| &mut m.u).input(),
            Variable::real("y", |m: &mut Self| &mut m.y).output(),
        ]
    }

    fn new() -> Self {
        Self { u: 0.0, y: 0.0 }
    }

    fn exit_initialization(&mut self, _log: &mut Log) -> Result<(), String> {
        Ok(())
    }

    fn do_step(&mut self, _t: f64, h: f64, _log: &mut Log) -> Result<(), String> {
        if self.u < 0.0 {
            panic!("deliberate panic: u = {} (100% on purpose)", self.u);
        }
        self.y += self.u * h;
        Ok(())
    }

    fn save_state(&self) -> Result<Vec<u8>, String> {
        Ok(self.y.to_le_bytes().to_vec())
    }

    fn load_state(&mut self, bytes: &[u8]) -> Result<(), String> {
        let b: [u8; 8] = bytes.try_into().map_err(|_| "expected 8 bytes")?;
        self.y = f64::from_le_bytes(b);
        Ok(())
    }
}

fmi2::export_fmi2!(Fixture);
