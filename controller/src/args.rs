//! The command-line values that name an engine mode and a weights precision, defined once for
//! `mmae-controller` and every `mmae` command that takes `--mode` or `--precision`, so the flag
//! values and their help read the same everywhere.

use mmae_engine::{Mode, Precision};

/// `--mode zci|pgci|smae`: how the network turns scans into commands.
#[derive(Debug, Clone, Copy, PartialEq, Eq, clap::ValueEnum)]
pub enum ModeArg {
    /// MMAE with zero command input.
    Zci,
    /// MMAE with the previously generated commands fed back.
    Pgci,
    /// Sensor-only autoencoder.
    Smae,
}

impl ModeArg {
    /// The flag value (`zci`, `pgci`, `smae`), as reports and file names use it.
    pub fn name(self) -> &'static str {
        match self {
            ModeArg::Zci => "zci",
            ModeArg::Pgci => "pgci",
            ModeArg::Smae => "smae",
        }
    }

    /// The engine's mode.
    pub fn mode(self) -> Mode {
        match self {
            ModeArg::Zci => Mode::Zci,
            ModeArg::Pgci => Mode::Pgci,
            ModeArg::Smae => Mode::Smae,
        }
    }
}

impl From<ModeArg> for Mode {
    fn from(arg: ModeArg) -> Mode {
        arg.mode()
    }
}

/// `--precision f32|f16`: how the weights are held while the engine runs.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default, clap::ValueEnum)]
pub enum PrecisionArg {
    /// 32-bit weights.
    #[default]
    F32,
    /// 16-bit weights (half the memory traffic; commands within 1e-3 of f32).
    F16,
}

impl PrecisionArg {
    /// The engine's precision.
    pub fn precision(self) -> Precision {
        match self {
            PrecisionArg::F32 => Precision::F32,
            PrecisionArg::F16 => Precision::F16,
        }
    }
}

impl From<PrecisionArg> for Precision {
    fn from(arg: PrecisionArg) -> Precision {
        arg.precision()
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use clap::ValueEnum;

    #[test]
    fn flag_values_name_the_engine_modes_and_precisions() {
        let modes: Vec<_> =
            ModeArg::value_variants().iter().map(|m| (m.to_possible_value().unwrap(), m.mode())).collect();
        let names: Vec<_> = modes.iter().map(|(v, _)| v.get_name().to_string()).collect();
        assert_eq!(names, ["zci", "pgci", "smae"]);
        for (arg, (_, mode)) in ModeArg::value_variants().iter().zip(&modes) {
            assert_eq!(arg.name(), arg.to_possible_value().unwrap().get_name());
            assert_eq!(Mode::from(*arg), *mode);
        }
        assert_eq!(
            [ModeArg::Zci.mode(), ModeArg::Pgci.mode(), ModeArg::Smae.mode()],
            [Mode::Zci, Mode::Pgci, Mode::Smae]
        );
        assert_eq!(ModeArg::from_str("pgci", false), Ok(ModeArg::Pgci));
        assert_eq!(Precision::from(PrecisionArg::from_str("f16", false).unwrap()), Precision::F16);
        assert_eq!(PrecisionArg::default().precision(), Precision::F32);
        assert!(PrecisionArg::from_str("f64", false).is_err());
    }
}
