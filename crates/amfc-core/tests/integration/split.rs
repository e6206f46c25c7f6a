//! The sampled loop split at a wire (docs/hil.md): the plant's end ([`PlantEnd`]: the plant and
//! the sensing end of the sensors, the command from outside) and the controller's end
//! ([`SampledLoop::period_on_reading`]), with only the sensing end's reading and the command
//! crossing between them as f64 bits, is the offline sampled run (`Scenario::simulate_with`)
//! bit for bit: the ideal loop, a real loop (a second-order valve, noise, quantisation, delay
//! and the differentiator at the controller's end) and a controller period of several RK4 steps.

use amfc_control::Measurement;
use amfc_core::control::AnyController;
use amfc_core::observe::{MemoryRecorder, Sample};
use amfc_core::plant::{ServoFamily, WithPlant};
use amfc_core::sampled::SampledLoop;
use amfc_core::scenario::{ControllerKind, Override, Scenario};

use crate::paper::load_text;

fn scenario(name: &str, overrides: &[&str]) -> Scenario {
    let o: Vec<Override> = overrides
        .iter()
        .map(|s| Override::parse(s).unwrap())
        .collect();
    Scenario::parse(&load_text(name), name, &o).unwrap()
}

/// The f64 as it crosses the wire: its little-endian bytes, read back.
fn across(x: f64) -> f64 {
    f64::from_le_bytes(x.to_le_bytes())
}

/// The split loop on the scenario's valve plant: the plant's samples and the commands.
struct Split<'a> {
    scenario: &'a Scenario,
    control: SampledLoop<AnyController>,
}

impl WithPlant for Split<'_> {
    type Output = (Vec<Sample>, Vec<f64>);

    fn with<P: ServoFamily>(mut self, plant: P) -> Self::Output {
        let s = self.scenario;
        let mut end = s.plant_end(plant).unwrap();
        let timing = s.timing();
        // The cases run whole controller periods.
        assert_eq!(timing.n_steps() % timing.controller_substeps, 0);
        let periods = timing.n_steps() / timing.controller_substeps;
        let mut rec = MemoryRecorder::new();
        let mut commands = Vec::new();
        for k in 0..=periods {
            // What a measurement datagram carries: t, r, v_meas and a_meas as their bits.
            let sensed = end.sensed();
            let wire = Measurement::new(
                across(sensed.t_s),
                across(sensed.r_m_per_s),
                across(sensed.v_m_per_s),
                across(sensed.a_m_per_s2),
            );
            let u = across(self.control.period_on_reading(&wire).unwrap());
            commands.push(u);
            if k == periods {
                rec.samples.push(end.sample(u).unwrap());
            } else {
                end.period(u, &mut rec).unwrap();
            }
        }
        (rec.samples, commands)
    }
}

fn split(s: &Scenario, kind: ControllerKind) -> (Vec<Sample>, Vec<f64>) {
    let control = s
        .sampled_loop(s.controller(kind).unwrap().unwrap())
        .unwrap();
    s.on_valve_plant(Split {
        scenario: s,
        control,
    })
}

fn offline(s: &Scenario, kind: ControllerKind) -> Vec<Sample> {
    let mut c = s.controller(kind).unwrap().unwrap();
    let mut rec = MemoryRecorder::new();
    s.simulate_with(&mut c, &mut rec).unwrap();
    rec.samples
}

#[test]
fn the_loop_split_at_the_wire_is_the_offline_sampled_run_bit_for_bit() {
    let cases = [
        ("fig4a", vec!["simulation.duration_s=0.05"]),
        (
            "fig4a",
            vec![
                "simulation.duration_s=0.045",
                "simulation.controller_period_s=1.5e-4",
            ],
        ),
        ("fig4a_real", vec!["simulation.duration_s=0.05"]),
        ("fig5", vec!["simulation.duration_s=0.03"]),
    ];
    for (name, sets) in cases {
        let s = scenario(name, &sets);
        for kind in [
            ControllerKind::Amfc,
            ControllerKind::Hgmfc,
            ControllerKind::Pid,
        ] {
            let (plant, commands) = split(&s, kind);
            let reference = offline(&s, kind);
            let label = format!("{name} {sets:?} {kind}");
            assert_eq!(plant.len(), reference.len(), "{label}");
            let substeps = s.timing().controller_substeps;
            assert_eq!(commands.len(), (reference.len() - 1) / substeps + 1);
            for (k, (a, b)) in plant.iter().zip(&reference).enumerate() {
                for (what, x, y) in [
                    ("t_s", a.t_s, b.t_s),
                    ("v_m_per_s", a.v_m_per_s, b.v_m_per_s),
                    ("a_m_per_s2", a.a_m_per_s2, b.a_m_per_s2),
                    ("p_l_pa", a.p_l_pa, b.p_l_pa),
                    ("i_ma", a.i_ma, b.i_ma),
                    ("f_load_n", a.f_load_n, b.f_load_n),
                    ("i_spool_ma", a.i_spool_ma, b.i_spool_ma),
                    ("v_meas_m_per_s", a.v_meas_m_per_s, b.v_meas_m_per_s),
                ] {
                    assert_eq!(
                        x.to_bits(),
                        y.to_bits(),
                        "{label}, row {k}, {what}: {x} vs {y}"
                    );
                }
                // The plant's end records the acceleration it sent: NaN where the controller's
                // end differentiates.
                if s.sensor().acceleration_at_controller() {
                    assert!(a.a_meas_m_per_s2.is_nan());
                } else {
                    assert_eq!(a.a_meas_m_per_s2.to_bits(), b.a_meas_m_per_s2.to_bits());
                }
                if k % substeps == 0 {
                    assert_eq!(
                        commands[k / substeps].to_bits(),
                        b.i_ma.to_bits(),
                        "{label}"
                    );
                }
            }
        }
    }
}

#[test]
fn the_plant_end_refuses_per_stage_sampling_and_a_non_finite_command() {
    let s = scenario("fig4a", &["simulation.sampling=\"per_stage\""]);
    let e = s.plant_end(s.plant()).unwrap_err().to_string();
    assert!(e.contains("simulation.sampling"), "{e}");
    let s = scenario("fig4a", &[]);
    let mut end = s.plant_end(s.plant()).unwrap();
    let mut rec = MemoryRecorder::new();
    let e = end.period(f64::NAN, &mut rec).unwrap_err().to_string();
    assert!(e.contains("t = 0"), "{e}");
    assert!(rec.samples.is_empty());
    // The command is limited to the valve's range, as the controller's end limits it.
    end.period(1e9, &mut rec).unwrap();
    assert_eq!(rec.samples[0].i_ma.to_bits(), 15f64.to_bits());
    assert_eq!(end.sample(-1e9).unwrap().i_ma.to_bits(), (-15f64).to_bits());
}
