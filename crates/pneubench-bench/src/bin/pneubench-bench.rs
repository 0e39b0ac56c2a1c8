//! Timing helpers for `bench/compare.sh` and `bench/scaling.sh`.
//!
//! - `pneubench-bench time-run nominal|realistic|orifice_stiff N`: runs the 2 s experiment N
//!   times in this process; prints `seconds_per_run=` (median) and `time_to_band_s=`
//!   (`orifice_stiff`: the stiffest accepted orifice chambers, [`ORIFICE_STIFF_2S`]).
//! - `pneubench-bench realistic-ratio N`: the realistic 2 s run with the exact plant step and
//!   with the former 20 fixed sub-steps, interleaved run by run in this process, N each;
//!   prints each median `seconds_per_run_*=` and `ratio_fixed20_over_exact=`.
//! - `pneubench-bench continuous-ratio N`: the nominal continuous 2 s run with the Rosenbrock
//!   integrator (default tolerance) and with the former 20 explicit fixed sub-steps,
//!   interleaved run by run in this process, N each; prints each median
//!   `seconds_per_run_*=`, `ratio_fixed20_over_rosenbrock=` and both `time_to_band_s`.
//! - `pneubench-bench continuous-accuracy N`: the nominal continuous 2 s run at each
//!   `continuous_tolerance` from 1e-4 to 1e-9 against the same run at 1e-10 (the tightest
//!   accepted): the largest position gap on the 1 kHz grid `max_dx_m=`, `time_to_band_s=`
//!   and its gap `dttb_s=`, the integrator's accepted and rejected steps, event iterations
//!   and right-hand side evaluations, and the median `seconds_per_run=` of N runs.
//! - `pneubench-bench continuous-lag fopdt|second_order|vent_dead_time|orifice DEAD_S N`: the
//!   realistic rig's 2 s run ([`REALISTIC_2S`]) in continuous mode with that valve and
//!   `valve_dead_time_s = DEAD_S` (fopdt 0: the realistic rig's own valve; the second-order
//!   valve's second time constant, above 0; the vent valve's delay from vent, its other keys
//!   their defaults; `orifice`: the fopdt valve with orifice chambers of the example's areas
//!   and dead volume), by the Rosenbrock integrator at each `continuous_tolerance`
//!   from 1e-4 to 1e-9 and by the fixed step at 20, 200 and 2000 sub-steps, against the
//!   Rosenbrock run at 1e-10: one line each with the largest position gap on the 1 kHz grid
//!   `max_dx_m=`, `time_to_band_s=` and its gap `dttb_s=`, and the median `seconds_per_run=`
//!   of N runs, all the cases timed interleaved run by run in this process.
//! - `pneubench-bench plant-ratio N`: the plant alone, replaying the realistic run's held
//!   valve commands (2000 ticks) into the exact step and into 20 fixed sub-steps per tick,
//!   interleaved, N each; prints the medians and `plant_ratio_fixed20_over_exact=`.
//! - `pneubench-bench bound-ratio N`: the realistic run's time-optimal bound by the search
//!   every run uses and by the former bisection, interleaved, N each; prints the medians,
//!   `bound_ratio_bisecting_over_interpolating=` and whether both gave the same bits.
//! - `pneubench-bench parts nominal|realistic N`: where a run's time goes, the parts timed
//!   interleaved round by round in this process, N each, medians: `whole=` (`simulate`: the
//!   run, its metrics, the air used and the time-optimal bound, the bound from the process's
//!   memo after the first run), `run=` (the run and its trace rows alone), `metrics=` (the
//!   metrics and the air used from the trace), `bound_search=` (the bound's search itself,
//!   as the first run of a case pays it) and, for `nominal`, `integrator=` (`Experiment::solve_states`,
//!   `pneubench.solve` of the Python package: the closed loop's Rosenbrock integration to
//!   each 1 ms sample, the positions and velocities only: the work a peer ODE solver does on
//!   the same grid, with no trace row, sensor or law output per sample).
//! - `pneubench-bench scale RUNS THREADS`: a campaign of RUNS realistic 2 s runs (one seed
//!   each) on THREADS worker threads; prints `runs_per_s=`, `wall_s=` and the process's peak
//!   resident memory `peak_rss_mib=` (VmHWM).

use pneubench_bench::{NOMINAL_CONTINUOUS_2S, ORIFICE_STIFF_2S, REALISTIC_2S, experiment};
use pneubench_plant::PlantIntegrator;
use std::time::Instant;

fn usage() -> ! {
    eprintln!(
        "usage: pneubench-bench time-run nominal|realistic|orifice_stiff N | continuous-ratio N | \
         continuous-accuracy N | continuous-lag fopdt|second_order|vent_dead_time|orifice DEAD_S N | realistic-ratio N | \
         plant-ratio N | bound-ratio N | parts nominal|realistic N | scale RUNS THREADS"
    );
    std::process::exit(2)
}

fn number(text: Option<String>) -> usize {
    text.and_then(|t| t.parse().ok())
        .filter(|n| *n > 0)
        .unwrap_or_else(|| usage())
}

fn peak_rss_mib() -> f64 {
    std::fs::read_to_string("/proc/self/status")
        .ok()
        .and_then(|s| {
            s.lines()
                .find(|l| l.starts_with("VmHWM:"))
                .map(str::to_string)
        })
        .and_then(|l| {
            l.split_whitespace()
                .nth(1)
                .and_then(|kb| kb.parse::<f64>().ok())
        })
        .map_or(f64::NAN, |kb| kb / 1024.0)
}

/// Runs two experiments `n` times each, interleaved run by run in this process, and prints
/// each median `seconds_per_run_NAME=`, `ratio_B_over_A=` and both `time_to_band_s`.
fn interleaved(
    a: (&str, &pneubench_sim::Experiment),
    b: (&str, &pneubench_sim::Experiment),
    n: usize,
) {
    let mut times = [Vec::with_capacity(n), Vec::with_capacity(n)];
    let mut bands = [None, None];
    for _ in 0..n {
        for (i, e) in [a.1, b.1].into_iter().enumerate() {
            let start = Instant::now();
            bands[i] = std::hint::black_box(e.simulate()).metrics.time_to_band_s;
            times[i].push(start.elapsed().as_secs_f64());
        }
    }
    for t in &mut times {
        t.sort_by(f64::total_cmp);
    }
    let (ma, mb) = (times[0][n / 2], times[1][n / 2]);
    println!("seconds_per_run_{}={ma:.6e}", a.0);
    println!("seconds_per_run_{}={mb:.6e}", b.0);
    println!("ratio_{}_over_{}={:.2}", b.0, a.0, mb / ma);
    println!(
        "time_to_band_s_{}={:?} time_to_band_s_{}={:?}",
        a.0, bands[0], b.0, bands[1]
    );
}

fn main() {
    pneubench_bench::quiet_on_broken_stdout();
    let mut args = std::env::args().skip(1);
    match args.next().as_deref() {
        Some("time-run") => {
            let text = match args.next().as_deref() {
                Some("nominal") => NOMINAL_CONTINUOUS_2S,
                Some("realistic") => REALISTIC_2S,
                Some("orifice_stiff") => ORIFICE_STIFF_2S,
                _ => usage(),
            };
            let n = number(args.next());
            let e = experiment(text);
            let mut times = Vec::with_capacity(n);
            let mut time_to_band = None;
            for _ in 0..n {
                let start = Instant::now();
                let outcome = std::hint::black_box(e.simulate());
                times.push(start.elapsed().as_secs_f64());
                time_to_band = outcome.metrics.time_to_band_s;
            }
            times.sort_by(f64::total_cmp);
            println!("seconds_per_run={:.6e}", times[n / 2]);
            println!(
                "time_to_band_s={}",
                time_to_band.map_or("null".into(), |t| format!("{t:.6}"))
            );
        }
        Some("continuous-ratio") => {
            let n = number(args.next());
            let rosenbrock = experiment(NOMINAL_CONTINUOUS_2S);
            let fixed = experiment(&format!(
                "{NOMINAL_CONTINUOUS_2S}continuous_integrator = \"fixed_step\"\n\
                 integrator_substeps = 20\n"
            ));
            interleaved(("rosenbrock", &rosenbrock), ("fixed20", &fixed), n);
        }
        Some("continuous-accuracy") => {
            let n = number(args.next());
            let with_tol = |tol: f64| {
                experiment(&format!(
                    "{NOMINAL_CONTINUOUS_2S}continuous_tolerance = {tol:e}\n"
                ))
            };
            let reference = with_tol(1e-10).simulate();
            let ttb_ref = reference.metrics.time_to_band_s;
            println!("reference tolerance=1e-10 time_to_band_s={ttb_ref:?}");
            for tol in [1e-4, 1e-5, 1e-6, 1e-7, 1e-8, 1e-9] {
                let e = with_tol(tol);
                let o = e.simulate();
                let max_dx = o.trace.max_position_gap(&reference.trace);
                // The same loop driven directly, for its step counts.
                let rig = e.rig();
                let trajectory = e.trajectory.as_core();
                let plant = rig.plant().clone();
                let mut closed =
                    pneubench_sim::rosenbrock::ClosedLoop::new(e.law, &trajectory, &plant, tol);
                let mut state = pneubench_sim::rosenbrock::LoopState::at_rest(
                    e.initial_position_m,
                    e.period_s / 20.0,
                );
                for k in 1..=e.periods {
                    closed.advance_to(&mut state, k as f64 * e.period_s);
                }
                let mut times: Vec<f64> = (0..n)
                    .map(|_| {
                        let start = Instant::now();
                        std::hint::black_box(e.simulate());
                        start.elapsed().as_secs_f64()
                    })
                    .collect();
                times.sort_by(f64::total_cmp);
                let ttb = o.metrics.time_to_band_s;
                let [accepted, rejected, events, evaluations] = closed.counts;
                println!(
                    "tolerance={tol:e} max_dx_m={max_dx:.2e} time_to_band_s={ttb:?} dttb_s={:.2e} \
                     accepted={accepted} rejected={rejected} event_iterations={events} \
                     evaluations={evaluations} seconds_per_run={:.6e}",
                    ttb.zip(ttb_ref).map_or(f64::NAN, |(a, b)| a - b),
                    times[n / 2]
                );
            }
        }
        Some("continuous-lag") => {
            let (valve, chambers) = match args.next().as_deref() {
                Some("fopdt") => ("fopdt", ""),
                Some("second_order") => ("second_order", ""),
                Some("vent_dead_time") => ("vent_dead_time", ""),
                // The fopdt valve with orifice chambers (examples/orifice_chambers.toml's
                // areas and dead volume).
                Some("orifice") => (
                    "fopdt",
                    "\nchamber_model = \"orifice\"\norifice_fill_area_m2 = 2e-7\n\
                     chamber_dead_volume_m3 = 2e-6",
                ),
                _ => usage(),
            };
            let dead_s: f64 = args
                .next()
                .and_then(|t| t.parse().ok())
                .filter(|d: &f64| *d >= 0.0)
                .unwrap_or_else(|| usage());
            let n = number(args.next());
            let base = format!(
                "{}continuous_integrator = ",
                REALISTIC_2S
                    .replace("control = \"sampled\"", "control = \"continuous\"")
                    .replace(
                        "valve = \"fopdt\"",
                        &format!("valve = \"{valve}\"{chambers}")
                    )
                    .replace(
                        "valve_time_constant_s = 0.02\n",
                        &format!("valve_time_constant_s = 0.02\nvalve_dead_time_s = {dead_s}\n"),
                    )
            );
            let reference = experiment(&format!(
                "{base}\"rosenbrock\"\ncontinuous_tolerance = 1e-10\n"
            ))
            .simulate();
            let mut cases: Vec<(String, pneubench_sim::Experiment)> =
                [1e-4, 1e-5, 1e-6, 1e-7, 1e-8, 1e-9]
                    .into_iter()
                    .map(|tol| {
                        let text =
                            format!("{base}\"rosenbrock\"\ncontinuous_tolerance = {tol:e}\n");
                        (format!("rosenbrock tolerance={tol:e}"), experiment(&text))
                    })
                    .collect();
            for substeps in [20, 200, 2000] {
                let text = format!("{base}\"fixed_step\"\nintegrator_substeps = {substeps}\n");
                cases.push((format!("fixed_step substeps={substeps}"), experiment(&text)));
            }
            let mut times = vec![Vec::with_capacity(n); cases.len()];
            for _ in 0..n {
                for (i, (_, e)) in cases.iter().enumerate() {
                    let start = Instant::now();
                    std::hint::black_box(e.simulate());
                    times[i].push(start.elapsed().as_secs_f64());
                }
            }
            let ttb_ref = reference.metrics.time_to_band_s;
            println!("reference rosenbrock tolerance=1e-10 time_to_band_s={ttb_ref:?}");
            for ((name, e), mut t) in cases.iter().zip(times) {
                t.sort_by(f64::total_cmp);
                let o = e.simulate();
                let max_dx = o.trace.max_position_gap(&reference.trace);
                let ttb = o.metrics.time_to_band_s;
                println!(
                    "{name} max_dx_m={max_dx:.2e} time_to_band_s={ttb:?} dttb_s={:.2e} \
                     seconds_per_run={:.6e}",
                    ttb.zip(ttb_ref).map_or(f64::NAN, |(a, b)| a - b),
                    t[n / 2]
                );
            }
        }
        Some("realistic-ratio") => {
            let n = number(args.next());
            let exact = experiment(REALISTIC_2S);
            let fixed = experiment(&format!(
                "{REALISTIC_2S}plant_integrator = \"fixed_step\"\nintegrator_substeps = 20\n"
            ));
            interleaved(("exact", &exact), ("fixed20", &fixed), n);
        }
        Some("plant-ratio") => {
            let n = number(args.next());
            let e = experiment(REALISTIC_2S);
            // The commands the realistic run held, tick by tick.
            let mut rig = e.rig();
            let mut board = e.board_loop(rig.counts_per_m());
            board.start();
            let trajectory = e.trajectory.as_core();
            let mut commands = Vec::with_capacity(e.periods as usize);
            for _ in 0..e.periods {
                board.supervisor.heartbeat();
                board.tick(&trajectory, &mut rig);
                commands.push(rig.regulated_pa());
                rig.advance();
            }
            let replay = |integrator: PlantIntegrator| {
                let start = Instant::now();
                let mut plant = e.rig().with_integrator(integrator);
                for &c in &commands {
                    let p = plant.plant_mut();
                    match integrator {
                        PlantIntegrator::FixedStep { substeps } => {
                            for _ in 0..substeps {
                                p.step(c);
                            }
                        }
                        _ => p.advance_exact(c, e.period_s, 1e-10, true),
                    }
                }
                std::hint::black_box(plant.plant().state());
                start.elapsed().as_secs_f64()
            };
            let (mut a, mut b) = (Vec::with_capacity(n), Vec::with_capacity(n));
            for _ in 0..n {
                a.push(replay(PlantIntegrator::DEFAULT));
                b.push(replay(PlantIntegrator::FixedStep { substeps: 20 }));
            }
            a.sort_by(f64::total_cmp);
            b.sort_by(f64::total_cmp);
            println!("plant_seconds_per_run_exact={:.6e}", a[n / 2]);
            println!("plant_seconds_per_run_fixed20={:.6e}", b[n / 2]);
            println!("plant_ratio_fixed20_over_exact={:.2}", b[n / 2] / a[n / 2]);
        }
        Some("bound-ratio") => {
            let n = number(args.next());
            let e = experiment(REALISTIC_2S);
            let model = e.bound_plant().model(1.0);
            let distance =
                e.trajectory.as_core().final_position_m(e.duration_s()) - e.initial_position_m;
            let mut times = [Vec::with_capacity(n), Vec::with_capacity(n)];
            let mut bounds = [None, None];
            for _ in 0..n {
                for (i, t) in times.iter_mut().enumerate() {
                    let start = Instant::now();
                    bounds[i] = std::hint::black_box(if i == 0 {
                        model.time_optimal_s(distance)
                    } else {
                        model.time_optimal_bisecting_s(distance)
                    });
                    t.push(start.elapsed().as_secs_f64());
                }
            }
            for t in &mut times {
                t.sort_by(f64::total_cmp);
            }
            let (a, b) = (times[0][n / 2], times[1][n / 2]);
            println!("bound_seconds_interpolating={a:.6e}");
            println!("bound_seconds_bisecting={b:.6e}");
            println!("bound_ratio_bisecting_over_interpolating={:.2}", b / a);
            println!(
                "bound_s_interpolating={:?} bound_s_bisecting={:?} same_bits={}",
                bounds[0],
                bounds[1],
                bounds[0].map(f64::to_bits) == bounds[1].map(f64::to_bits)
            );
        }
        Some("parts") => {
            let nominal = match args.next().as_deref() {
                Some("nominal") => true,
                Some("realistic") => false,
                _ => usage(),
            };
            let n = number(args.next());
            let e = experiment(if nominal {
                NOMINAL_CONTINUOUS_2S
            } else {
                REALISTIC_2S
            });
            let trajectory = e.trajectory.as_core();
            let target = trajectory.final_position_m(e.duration_s());
            let distance = target - e.initial_position_m;
            let model = e
                .bound_plant()
                .model(if distance < 0.0 { -1.0 } else { 1.0 });
            let trace = e.run();
            let integrator = || {
                e.solve_states()
                    .expect("the nominal run takes the Rosenbrock path")
            };
            let names = ["whole", "run", "metrics", "bound_search", "integrator"];
            let parts = if nominal { 5 } else { 4 };
            let mut times: Vec<Vec<f64>> = vec![Vec::with_capacity(n); parts];
            for _ in 0..n {
                for (i, t) in times.iter_mut().enumerate() {
                    let start = Instant::now();
                    match i {
                        0 => drop(std::hint::black_box(e.simulate())),
                        1 => drop(std::hint::black_box(e.run())),
                        2 => {
                            std::hint::black_box(pneubench_experiment::metrics::compute(
                                &trace.rows,
                                &e.trajectory,
                                e.initial_position_m,
                                &e.metrics,
                            ));
                            std::hint::black_box(pneubench_experiment::effort::air_used_l(
                                &trace.rows,
                                &e.plant.rig,
                                pneubench_experiment::effort::DEAD_VOLUME_M3,
                            ));
                        }
                        3 => drop(std::hint::black_box(model.time_optimal_s(distance.abs()))),
                        _ => drop(std::hint::black_box(integrator())),
                    }
                    t.push(start.elapsed().as_secs_f64());
                }
            }
            for (name, t) in names.iter().zip(&mut times) {
                t.sort_by(f64::total_cmp);
                println!("{name}={:.6e}", t[n / 2]);
            }
        }
        Some("scale") => {
            let (runs, threads) = (number(args.next()), number(args.next()));
            let seeds: Vec<String> = (1..=runs).map(|s| s.to_string()).collect();
            let text = format!(
                "name = \"scale\"\n[defaults]\nplant = {{ valve = \"fopdt\", encoder_counts_per_inch = 2000, static_friction_n = 0.9 }}\n\
                 [[cases]]\nname = \"r\"\n[cases.matrix]\n\"run.seed\" = [{}]\n",
                seeds.join(", ")
            );
            let campaign =
                pneubench_lab::Campaign::from_toml_str(&text, "<scale>").expect("scale campaign");
            let pool = rayon::ThreadPoolBuilder::new()
                .num_threads(threads)
                .build()
                .expect("thread pool");
            let start = Instant::now();
            let results = pool.install(|| campaign.run(None, &|| {})).expect("runs");
            let wall = start.elapsed().as_secs_f64();
            std::hint::black_box(&results);
            println!(
                "runs={runs} threads={threads} wall_s={wall:.4} runs_per_s={:.1} peak_rss_mib={:.1}",
                runs as f64 / wall,
                peak_rss_mib()
            );
        }
        _ => usage(),
    }
}
