//! Whole-model tests: equilibrium, window boundaries, discards, parameter errors, and a
//! property test over the parameter box.

use super::state::STATES;
use super::*;
use crate::model_description::{AirSpringModel, BaseType, RoadSource, VARIABLES};

fn run(model: &mut Model, duration: f64, comm: f64) {
    let steps = (duration / comm).round() as usize;
    for _ in 0..steps {
        model.do_step(comm).unwrap();
    }
}

#[test]
fn model_exchange_state_order_is_the_solver_order() {
    let expected = [
        vr::z_s,
        vr::vz_s,
        vr::z_u,
        vr::vz_u,
        vr::wk_x1,
        vr::wk_x2,
        vr::wk_x3,
        vr::wk_x4,
        vr::wk_x5,
        vr::wk_x6,
        vr::wk_x7,
        vr::wk_x8,
        vr::int_aw2,
        vr::int_Ft2,
        vr::int_z2,
        vr::int_aw4,
        vr::int_off,
    ];
    let states: Vec<u32> = crate::model_description::STATES
        .iter()
        .map(|s| s.0)
        .collect();
    assert_eq!(states, expected);
    assert_eq!(states.len(), STATES);
}

#[test]
fn static_equilibrium_stays_put() {
    let mut m = Model::new();
    m.variables.parameters.roadSource = RoadSource::External;
    m.setup_experiment(0.0, Some(5.0));
    m.initialize().unwrap();
    run(&mut m, 5.0, 0.01);
    let o = &m.variables.outputs;
    assert_eq!((o.z_s, o.z_u, o.a_s, o.F_t), (0.0, 0.0, 0.0, 0.0));
}

#[test]
fn window_and_bins_are_exact() {
    let mut m = Model::new();
    m.variables.parameters.evaluationStart = 0.0123;
    m.setup_experiment(0.0, Some(3.0));
    m.initialize().unwrap();
    // An odd communication step that is no multiple of the substep or bin.
    run(&mut m, 3.0 - 0.0007, 0.0037);
    let o = &m.variables.outputs;
    assert!((o.evaluationTime - (m.time() - 0.0123)).abs() < 1e-9);
    assert!(o.MTVV > 0.0 && o.a_wb > 0.0);
}

#[test]
fn collapse_is_a_discard_with_the_time_reached() {
    let mut m = Model::new();
    let p = &mut m.variables.parameters;
    p.roadSource = RoadSource::External;
    p.tyreLiftOff = false;
    // The linear spring has no gas-law stiffening, so a large bump can collapse the bag.
    p.airSpring = AirSpringModel::Linear;
    m.setup_experiment(0.0, None);
    m.initialize().unwrap();
    // A road step of 1 m upward pushes the axle far into the bag (V_0 / alpha = 0.37 m).
    m.variables.inputs.q_in = 1.0;
    let mut outcome = Ok(0);
    for _ in 0..200 {
        outcome = m.do_step(0.01);
        if outcome.is_err() {
            break;
        }
    }
    match outcome {
        Err(ModelError::Discard {
            message,
            last_successful_time,
        }) => {
            assert!(message.contains("V_e"), "{message}");
            assert!(last_successful_time > 0.0 && last_successful_time == m.time());
            assert!(m.variables.outputs.V_e > 0.0);
        }
        other => panic!("expected a discard, got {other:?}"),
    }
}

#[test]
fn invalid_parameters_are_named() {
    let mut m = Model::new();
    m.variables.parameters.m_s = -1.0;
    let e = m.initialize().unwrap_err().to_string();
    assert!(e.contains("m_s") && e.contains("allowed (0, +inf)"), "{e}");
    let mut m = Model::new();
    m.variables.parameters.v = 40.0;
    let e = m.initialize().unwrap_err().to_string();
    assert!(e.contains("sample-rate limit"), "{e}");
}

mod properties {
    use super::*;
    use crate::model_description::RoadClass;
    use proptest::prelude::*;

    fn road_class(i: u8) -> RoadClass {
        RoadClass::from_i32(i32::from(i)).unwrap_or(RoadClass::B)
    }

    proptest! {
        #![proptest_config(ProptestConfig::with_cases(48))]

        /// Any valid parameter set gives finite outputs, or a Discard that leaves finite
        /// outputs behind; never a NaN.
        #[test]
        fn outputs_are_finite_for_any_valid_parameters(
            m_s in 50.0..50_000.0f64, m_u in 10.0..5_000.0f64, c in 0.0..2e5f64,
            k_t in 1e4..1e7f64, c_t in 0.0..2e4f64, p_0 in -5e4..8e6f64, v_0 in 0.002..0.2f64,
            a_0 in 0.005..0.5f64, n in 1.0..1.4f64, beta in -0.1..0.1f64, v in 0.0..30.0f64,
            class in 1u8..=8, lift_off in any::<bool>(), levelling in any::<bool>(), linear in any::<bool>(),
            seed in any::<i32>(),
        ) {
            let mut m = Model::new();
            let p = &mut m.variables.parameters;
            (p.m_s, p.m_u, p.c, p.k_t, p.c_t, p.p_0, p.V_0, p.A_0, p.alpha, p.n, p.beta, p.v) =
                (m_s, m_u, c, k_t, c_t, p_0, v_0, a_0, a_0, n, beta, v);
            p.roadClass = road_class(class);
            p.tyreLiftOff = lift_off;
            p.levelling = levelling;
            p.airSpring = if linear { AirSpringModel::Linear } else { AirSpringModel::Nonlinear };
            p.roadSeed = seed;
            p.roadHarmonics = 200;
            p.evaluationStart = 0.2;
            m.setup_experiment(0.0, Some(1.0));
            m.initialize().unwrap();
            let mut result = Ok(0);
            for _ in 0..20 {
                result = m.do_step(0.05);
                if result.is_err() {
                    break;
                }
            }
            prop_assert!(matches!(result, Ok(_) | Err(ModelError::Discard { .. })), "{result:?}");
            for info in VARIABLES.iter().filter(|i| i.base_type == BaseType::Real) {
                let value = m.variables.get_real(info.value_reference).unwrap();
                prop_assert!(value.is_finite(), "{} = {value}", info.name);
            }
        }
    }
}
