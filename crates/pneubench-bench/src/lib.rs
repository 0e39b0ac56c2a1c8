//! Benchmarks of pneubench live in `benches/`; run them with `cargo bench -p pneubench-bench`.
//! This library holds the configs they share.

/// The realistic rig of the benchmarks: sampled at 1 kHz, fopdt valve (20 ms), 0.9 N static
/// friction, 2000 counts/in encoder quantization, a 1.5 in step with scheme 2, 2 s.
pub const REALISTIC_2S: &str = "[plant]\nvalve = \"fopdt\"\nvalve_time_constant_s = 0.02\n\
    encoder_counts_per_inch = 2000\nstatic_friction_n = 0.9\n[controller]\nscheme = \"smc2\"\n\
    [trajectory]\ntarget_mm = 38.1\n[run]\ncontrol = \"sampled\"\nduration_s = 2.0\n";

/// The stiffest accepted orifice chambers on the chapter 5 rig: the narrowest band (10 Pa),
/// the widest orifices (1e-4 m²), a dead volume near its bound (4e-8 m³); scheme 2 with
/// Table 4.1 gains, a 1.5 in step, 2 s (the plant's implicit step's benchmark).
pub const ORIFICE_STIFF_2S: &str = "[plant]\nrig = \"thesis_chapter_5\"\nchamber_model = \"orifice\"\n\
    orifice_proportional_band_pa = 10\norifice_fill_area_m2 = 1e-4\nchamber_dead_volume_m3 = 4e-8\n\
    [controller]\nscheme = \"smc2\"\ngains = \"table_4_1\"\n[trajectory]\nkind = \"step\"\n\
    target_mm = 38.1\n[run]\nduration_s = 2.0\n";

/// The nominal model of the speed comparison: ideal valve, viscous plus Coulomb friction
/// (static equal to Coulomb), scheme 2 with Table 4.1 gains, a 1.5 in step, 2 s, continuous.
pub const NOMINAL_CONTINUOUS_2S: &str = "[plant]\nvalve = \"ideal\"\nencoder_counts_per_inch = 0\n\
    static_friction_n = 0.8\nadc_bits = 0\n[controller]\nscheme = \"smc2\"\n[trajectory]\n\
    target_mm = 38.1\n[run]\ncontrol = \"continuous\"\nduration_s = 2.0\n";

/// A validated experiment from config text.
pub fn experiment(text: &str) -> pneubench_sim::Experiment {
    let config =
        pneubench_sim::Config::from_toml_str(text, "<bench>").expect("bench config parses");
    pneubench_sim::Experiment::from_config(&config, "<bench>").expect("bench config is valid")
}

/// Makes a closed standard output (`pneubench-bench ... | head -1`) end the process quietly
/// with status 141 (128 + SIGPIPE), as other tools end, instead of a panic message from
/// `println!`. Any other panic keeps the default report.
pub fn quiet_on_broken_stdout() {
    let default = std::panic::take_hook();
    std::panic::set_hook(Box::new(move |info| {
        let text = info
            .payload()
            .downcast_ref::<String>()
            .map(String::as_str)
            .unwrap_or("");
        if text.starts_with("failed printing to stdout") && text.contains("Broken pipe") {
            std::process::exit(141);
        }
        default(info);
    }));
}
