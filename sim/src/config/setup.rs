use halo_tasks::ConfigError;
use halo_tasks::config::HaloConfig;

use super::SimConfig;

/// A simulated run's whole configuration: what flies (`halo`, the same schema `halo fly`
/// reads) and the world it flies in (`sim`).
#[derive(Debug, Clone, Default, PartialEq)]
pub struct SimSetup {
    pub halo: HaloConfig,
    pub sim: SimConfig,
}

impl SimSetup {
    /// `halo` with its `[sim]` section parsed and checked; each problem names the file and
    /// the dotted key (`sim.gps.rate_hz`), as halo's own sections do.
    pub fn from_halo(mut halo: HaloConfig) -> Result<Self, ConfigError> {
        let section = std::mem::take(&mut halo.sim);
        let sim = halo.parse_section("sim", &section)?;
        Ok(Self { halo, sim })
    }

    /// The defaults layered with each file in order (later files win), checked.
    pub fn load(files: &[impl AsRef<std::path::Path>]) -> Result<Self, ConfigError> {
        Self::from_halo(HaloConfig::load(files)?)
    }

    /// The defaults, a built-in profile, files, then in-memory overrides (e.g. from flags).
    pub fn load_with_overrides(
        profile: (&str, &str),
        files: &[impl AsRef<std::path::Path>],
        overrides: &[(&str, &str)],
    ) -> Result<Self, ConfigError> {
        Self::from_halo(HaloConfig::load_with_overrides(profile, files, overrides)?)
    }

    /// The defaults layered with in-memory TOML documents `(label, text)`, checked.
    pub fn from_layers(documents: &[(&str, &str)]) -> Result<Self, ConfigError> {
        Self::from_halo(HaloConfig::from_layers(documents)?)
    }

    /// The effective config as TOML, the `[sim]` section included with its defaults.
    pub fn to_toml(&self) -> String {
        let mut text = self.halo.to_toml();
        // Plain data structs serialise; an error here is a schema bug, shown in the output.
        let sim = toml::to_string_pretty(&SimOnly { sim: &self.sim })
            .unwrap_or_else(|e| format!("# cannot serialise [sim]: {e}\n"));
        text.push('\n');
        text.push_str(&sim);
        text
    }
}

#[derive(serde::Serialize)]
struct SimOnly<'a> {
    sim: &'a SimConfig,
}

#[cfg(test)]
mod tests {
    #![allow(clippy::unwrap_used)]
    use super::*;

    #[test]
    fn a_bad_sim_value_is_blamed_on_the_file_that_set_it() {
        let e = SimSetup::from_layers(&[
            ("base.toml", "[sim.gps]\nrate_hz = 0\n"),
            (
                "top.toml",
                "[sim]\nseed = 3\n[sim.imu]\nvelocity_sigma_mps = -0.1\n",
            ),
        ])
        .unwrap_err();
        let found: Vec<(&str, &str)> = e
            .problems
            .iter()
            .map(|p| (p.file.as_str(), p.key.as_str()))
            .collect();
        assert_eq!(
            found,
            vec![
                ("base.toml", "sim.gps.rate_hz"),
                ("top.toml", "sim.imu.velocity_sigma_mps")
            ],
            "{e}"
        );
    }

    #[test]
    fn an_unknown_sim_key_names_its_file_and_a_suggestion() {
        let e = SimSetup::from_layers(&[
            ("a.toml", "[sim]\nseed = 1\n"),
            ("b.toml", "[sim.gps]\nrate_hx = 2\n"),
        ])
        .unwrap_err();
        assert_eq!(e.problems.len(), 1, "{e}");
        let p = &e.problems[0];
        assert_eq!(
            (p.file.as_str(), p.key.as_str()),
            ("b.toml", "sim.gps.rate_hx"),
            "{e}"
        );
        assert!(p.message.contains("did you mean `rate_hz`?"), "{p:?}");
    }

    #[test]
    fn later_layers_win_inside_sim_too() {
        let setup = SimSetup::from_layers(&[
            ("a.toml", "[sim]\nworld = \"forest\"\nseed = 4\n"),
            ("b.toml", "[sim]\nseed = 9\n"),
        ])
        .unwrap();
        assert_eq!((setup.sim.world.as_str(), setup.sim.seed), ("forest", 9));
        assert!(
            setup.halo.sim.is_empty(),
            "the typed section is the only copy"
        );
    }

    #[test]
    fn the_effective_config_round_trips_through_toml() {
        let setup = SimSetup::from_layers(&[("a.toml", "[sim]\nworld = \"forest\"\n")]).unwrap();
        let again = SimSetup::from_layers(&[("effective.toml", &setup.to_toml())]).unwrap();
        assert_eq!(setup, again);
    }
}
