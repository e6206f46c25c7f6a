//! Why a design is impossible, in terms of the keys a user wrote: each failure of
//! [`super::AmfcDesign::compute`] that plant values can cause names those values, the equation
//! they enter and the term that decides it, and blames the value farthest outside its typical
//! range ([`crate::plausibility::typical_range`]: a unit typo such as 343 for 3.43e8 Pa) when
//! there is one.

use crate::error::{Error, Num};
use crate::plant::ServoParams;
use crate::plausibility::{farthest_outside, g5};

/// `B = plant.viscous_damping_n_s_per_m = 88.2, A = ...` for the given symbols.
fn named(values: &[(&str, &str, f64)]) -> String {
    values
        .iter()
        .map(|(symbol, key, value)| format!("{symbol} = {key} = {}", Num(*value)))
        .collect::<Vec<_>>()
        .join(", ")
}

/// The error for a plant-derived quantity that makes the design impossible. `how` says how,
/// with the values (it follows "makes the AMFC design impossible: "); `keys` are the plant
/// keys it comes from. The key farthest outside its typical range is blamed; with none,
/// `fallback` is.
fn blame(how: String, keys: &[(&str, &str, f64)], fallback: Error) -> Error {
    let keys: Vec<(&str, f64)> = keys.iter().map(|(_, k, v)| (*k, *v)).collect();
    match farthest_outside(&keys) {
        Some((key, value, outside)) => Error::Culprit {
            field: key.into(),
            value,
            message: format!("{outside} and makes the AMFC design impossible: {how}"),
        },
        None => fallback,
    }
}

/// Z2min = z_p,min / z_m above Z2max (or not a number): eqns 42-43, with the term of z_p,min
/// that decides it.
pub(super) fn z2_min_too_large(
    sp: &ServoParams,
    z_m: f64,
    leakage_term: f64,
    viscous_term: f64,
    z2_max: f64,
) -> Error {
    let z_p_min = leakage_term + viscous_term;
    let z2_min = z_p_min / z_m;
    let leakage = [
        ("C_t", "plant.leakage_m5_per_n_s", sp.leakage_m5_per_n_s),
        ("A", "plant.piston_area_m2", sp.piston_area_m2),
        ("beta", "plant.bulk_modulus_pa", sp.bulk_modulus_pa),
        ("M", "plant.mass_kg", sp.mass_kg),
        ("V_t", "plant.total_volume_m3", sp.total_volume_m3),
    ];
    let viscous = [
        (
            "B",
            "plant.viscous_damping_n_s_per_m",
            sp.viscous_damping_n_s_per_m,
        ),
        ("A", "plant.piston_area_m2", sp.piston_area_m2),
        ("V_t", "plant.total_volume_m3", sp.total_volume_m3),
        ("beta", "plant.bulk_modulus_pa", sp.bulk_modulus_pa),
        ("M", "plant.mass_kg", sp.mass_kg),
    ];
    const LEAK: &str = "the leakage term (C_t/A) sqrt(beta M / V_t)";
    const VISC: &str = "the viscous term (B/(4A)) sqrt(V_t / (beta M))";
    // The term that decides z_p,min: one that is not finite, or nine tenths of the sum.
    let (term, values): (String, Vec<(&str, &str, f64)>) =
        if !leakage_term.is_finite() || leakage_term >= 9.0 * viscous_term {
            (
                format!("z_p,min = {}, mostly {LEAK}", g5(z_p_min)),
                leakage.to_vec(),
            )
        } else if !viscous_term.is_finite() || viscous_term >= 9.0 * leakage_term {
            (
                format!("z_p,min = {}, mostly {VISC}", g5(z_p_min)),
                viscous.to_vec(),
            )
        } else {
            let mut both = leakage.to_vec();
            both.insert(0, viscous[0]);
            (
                format!(
                    "z_p,min = {} + {}, {LEAK} plus {VISC}",
                    g5(leakage_term),
                    g5(viscous_term)
                ),
                both,
            )
        };
    let detail = format!(
        "{term}, with {}, and z_m = model.damping_ratio = {}",
        named(&values),
        Num(z_m)
    );
    let how = format!(
        "Z2min = z_p,min / z_m = {} exceeds amfc.z2_max = {} (eqns 42-43); {detail}",
        g5(z2_min),
        Num(z2_max)
    );
    let fallback = Error::Culprit {
        field: "amfc.z2_max".into(),
        value: z2_max,
        message: format!(
            "must be >= Z2min = z_p,min / z_m = {} (eqns 42-43); {detail}; raise amfc.z2_max to at least {}, or change those values",
            g5(z2_min),
            g5(z2_min)
        ),
    };
    blame(how, &values, fallback)
}

/// w_p = sqrt(4 beta A^2 / (V_t M)) not a finite positive number.
pub(super) fn w_p_not_finite(sp: &ServoParams, w_p: f64) -> Error {
    let values = [
        ("beta", "plant.bulk_modulus_pa", sp.bulk_modulus_pa),
        ("A", "plant.piston_area_m2", sp.piston_area_m2),
        ("V_t", "plant.total_volume_m3", sp.total_volume_m3),
        ("M", "plant.mass_kg", sp.mass_kg),
    ];
    let how = format!(
        "the plant's natural frequency w_p = sqrt(4 beta A^2 / (V_t M)) is {} rad/s, with {}",
        Num(w_p),
        named(&values)
    );
    let fallback = Error::Inconsistent {
        field: "plant".into(),
        message: format!("{how}, which the AMFC design cannot use"),
    };
    blame(how, &values, fallback)
}

/// xi_b of eqn 26 (no `amfc.xi_b` given) not a finite number.
pub(super) fn xi_b_not_finite(sp: &ServoParams, z1: f64, k_q_max: f64, xi_b: f64) -> Error {
    let values = [
        ("K_i", "plant.flow_gain", sp.flow_gain),
        ("Ps", "plant.supply_pressure_pa", sp.supply_pressure_pa),
        ("A", "plant.piston_area_m2", sp.piston_area_m2),
    ];
    let how = format!(
        "eqn 26 gives xi_b = w_m^2 max |1 - Z1^2 K_q / A| = {} over the K_q range of eqn 33 (K_q,max = K_i sqrt(Ps (1 + C_p)) = {} m^3/(s mA), Z1 = {}), with {}",
        Num(xi_b),
        Num(k_q_max),
        Num(z1),
        named(&values)
    );
    let fallback = Error::Inconsistent {
        field: "amfc.xi_b".into(),
        message: format!("{how}; give amfc.xi_b, or change those values"),
    };
    blame(how, &values, fallback)
}

#[cfg(test)]
mod tests {
    use crate::design::AmfcSettings;
    use crate::model::ReferenceModel;
    use crate::plant::{LoadLaw, Servo, ServoParams};
    use crate::reference::Reference;

    use super::super::AmfcDesign;

    fn design_error(params: ServoParams, settings: AmfcSettings) -> String {
        let servo = Servo::new(params, LoadLaw::quadratic(4.9e6)).unwrap();
        let model = ReferenceModel::second_order(165.44, 0.72).unwrap();
        AmfcDesign::compute(
            &servo,
            &model,
            &settings,
            &Reference::step(0.015),
            50e-6,
            0.2,
            50e-6,
        )
        .unwrap_err()
        .to_string()
    }

    fn paper(edit: impl FnOnce(&mut ServoParams)) -> String {
        let mut p = ServoParams::paper();
        edit(&mut p);
        design_error(p, AmfcSettings::paper())
    }

    #[test]
    fn a_plant_value_that_makes_z2min_too_large_is_named_with_its_term() {
        assert_eq!(
            paper(|p| p.bulk_modulus_pa = 343.0),
            "plant.bulk_modulus_pa = 343 is 2.92e4 times below the typical range, 1e7 to 1e10 Pa (a unit typo?) and makes the AMFC design impossible: Z2min = z_p,min / z_m = 6.2986 exceeds amfc.z2_max = 5 (eqns 42-43); z_p,min = 4.535, mostly the viscous term (B/(4A)) sqrt(V_t / (beta M)), with B = plant.viscous_damping_n_s_per_m = 88.2, A = plant.piston_area_m2 = 0.00152, V_t = plant.total_volume_m3 = 0.00179, beta = plant.bulk_modulus_pa = 343, M = plant.mass_kg = 53.4, and z_m = model.damping_ratio = 0.72"
        );
        let volume = paper(|p| p.total_volume_m3 = 1790.0);
        assert!(
            volume.starts_with("plant.total_volume_m3 = 1790 is 1790 times above the typical range, 1e-7 to 1 m^3 (a unit typo?) and makes the AMFC design impossible: Z2min = z_p,min / z_m = 6.2986 exceeds"),
            "{volume}"
        );
        for (mass, start) in [
            (
                1e300,
                "plant.mass_kg = 1e300 is 1e294 times above the typical range, 0.001 to 1e6 kg (a unit typo?) and makes the AMFC design impossible: Z2min = z_p,min / z_m = inf exceeds amfc.z2_max = 5 (eqns 42-43); z_p,min = inf, mostly the leakage term",
            ),
            (
                1e-300,
                "plant.mass_kg = 1e-300 is 1e297 times below the typical range, 0.001 to 1e6 kg (a unit typo?) and makes the AMFC design impossible: Z2min = z_p,min / z_m = 4.6027e148 exceeds amfc.z2_max = 5 (eqns 42-43); z_p,min = 3.3139e148, mostly the viscous term",
            ),
        ] {
            let msg = paper(|p| p.mass_kg = mass);
            assert!(msg.starts_with(start), "{msg}");
            assert!(msg.contains(&format!("M = plant.mass_kg = {mass:e}")), "{msg}");
        }
        let leak = paper(|p| p.leakage_m5_per_n_s = 1e10);
        assert!(
            leak.starts_with("plant.leakage_m5_per_n_s = 10000000000 is 1e19 times the largest typical value, 1e-9 m^5/(N s) (a unit typo?) and makes the AMFC design impossible: Z2min = z_p,min / z_m = 2.9229e19 exceeds amfc.z2_max = 5 (eqns 42-43); z_p,min = 2.1045e19, mostly the leakage term (C_t/A) sqrt(beta M / V_t), with C_t = plant.leakage_m5_per_n_s = 10000000000"),
            "{leak}"
        );
        // 0 x inf is NaN, and a NaN Z2min is no design either.
        let nan = paper(|p| {
            p.leakage_m5_per_n_s = 0.0;
            p.mass_kg = 1e300;
        });
        assert!(nan.starts_with("plant.mass_kg = 1e300 is"), "{nan}");
        assert!(nan.contains("Z2min = z_p,min / z_m = NaN"), "{nan}");
        // Two terms of a size are both named.
        let mut settings = AmfcSettings::paper();
        settings.z2_max = 0.001;
        let params = ServoParams {
            leakage_m5_per_n_s: 2.24e-12,
            ..ServoParams::paper()
        };
        let both = design_error(params, settings);
        assert!(
            both.contains("; z_p,min = 0.0047141 + 0.004535, the leakage term (C_t/A) sqrt(beta M / V_t) plus the viscous term (B/(4A)) sqrt(V_t / (beta M)), with B = plant.viscous_damping_n_s_per_m = 88.2, C_t = plant.leakage_m5_per_n_s = 2.24e-12"),
            "{both}"
        );
    }

    #[test]
    fn a_z2_max_below_a_typical_plants_z2min_is_blamed_with_the_plant_values() {
        let mut s = AmfcSettings::paper();
        s.z2_max = 0.001;
        assert_eq!(
            design_error(ServoParams::paper(), s),
            "amfc.z2_max = 0.001 must be >= Z2min = z_p,min / z_m = 0.0069533 (eqns 42-43); z_p,min = 0.0050064, mostly the viscous term (B/(4A)) sqrt(V_t / (beta M)), with B = plant.viscous_damping_n_s_per_m = 88.2, A = plant.piston_area_m2 = 0.00152, V_t = plant.total_volume_m3 = 0.00179, beta = plant.bulk_modulus_pa = 343000000, M = plant.mass_kg = 53.4, and z_m = model.damping_ratio = 0.72; raise amfc.z2_max to at least 0.0069533, or change those values"
        );
    }

    #[test]
    fn an_eqn_26_xi_b_that_overflows_names_the_valve() {
        let mut s = AmfcSettings::paper();
        s.xi_b = None;
        let mut p = ServoParams::paper();
        p.flow_gain = 1e300;
        p.supply_pressure_pa = 1e300;
        let msg = design_error(p, s);
        assert!(
            msg.starts_with("plant.flow_gain = 1e300 is 1e306 times above the typical range, 1e-12 to 1e-6 m^4/(s mA sqrt(N)) (a unit typo?) and makes the AMFC design impossible: eqn 26 gives xi_b = w_m^2 max |1 - Z1^2 K_q / A| = inf"),
            "{msg}"
        );
    }

    #[test]
    fn a_natural_frequency_that_overflows_names_the_plant() {
        let msg = paper(|p| {
            p.bulk_modulus_pa = 1e300;
            p.piston_area_m2 = 1e10;
        });
        assert!(
            msg.starts_with("plant.bulk_modulus_pa = 1e300 is 1e290 times above the typical range, 1e7 to 1e10 Pa (a unit typo?) and makes the AMFC design impossible: the plant's natural frequency w_p = sqrt(4 beta A^2 / (V_t M)) is inf rad/s"),
            "{msg}"
        );
    }
}
