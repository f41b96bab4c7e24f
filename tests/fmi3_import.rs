//! Integration tests that drive the packaged FMI 3.0 FMU through the `fmi` crate's FMI 3.0
//! importer: they load `target/fmu/fmi3/QuarterCarAirSuspension.fmu` (or `$QCAR_FMU3`),
//! `dlopen` its binary from `binaries/x86_64-linux/` and call only exported `fmi3*` functions.
//! Co-Simulation is compared bit for bit with the FMI 2.0 FMU driven through the same crate's
//! FMI 2.0 importer; Model Exchange is integrated by an importer-side RK4.
//!
//! Build the FMUs first: `scripts/build_fmu.sh`.

use std::path::PathBuf;

use fmi::EventFlags;
use fmi::fmi2::import::Fmi2Import;
use fmi::fmi2::instance::{CoSimulation as _, Common as _};
use fmi::fmi3::import::Fmi3Import;
use fmi::fmi3::{CoSimulation, Common, Fmi3Error, Fmi3Model, GetSet, ModelExchange};
use quarter_car_air_suspension::fmi3::model_description::{EVENT_INDICATORS, TIME};
use quarter_car_air_suspension::model_description::vr;

mod common;

/// Packaged from the library this test run was built with (plain `cargo test` needs no
/// packaging step; QCAR_FMU / QCAR_FMU3 still override).
fn fmu_dir() -> PathBuf {
    common::packaged_fmu_dir()
}

fn import3() -> Fmi3Import {
    let path = std::env::var_os("QCAR_FMU3")
        .map(PathBuf::from)
        .unwrap_or_else(|| fmu_dir().join("fmi3").join("QuarterCarAirSuspension.fmu"));
    assert!(
        path.is_file(),
        "{} does not exist: run scripts/build_fmu.sh first",
        path.display()
    );
    fmi::import::from_path::<Fmi3Import>(&path)
        .unwrap_or_else(|e| panic!("the fmi crate cannot import {}: {e}", path.display()))
}

fn import2() -> Fmi2Import {
    let path = std::env::var_os("QCAR_FMU")
        .map(PathBuf::from)
        .unwrap_or_else(|| fmu_dir().join("QuarterCarAirSuspension.fmu"));
    fmi::import::from_path::<Fmi2Import>(&path)
        .unwrap_or_else(|e| panic!("the fmi crate cannot import {}: {e}", path.display()))
}

const OUTPUTS: [u32; 8] = [
    vr::z_s,
    vr::z_u,
    vr::F_t,
    vr::a_w,
    vr::a_wb,
    vr::DLC,
    vr::MTVV,
    vr::VDV,
];

#[test]
fn co_simulation_equals_fmi2_bit_for_bit() {
    let (stop, h) = (12.0, 0.01);
    let import3 = import3();
    let mut cs3 = import3
        .instantiate_cs("cs3", false, false, false, false, &[])
        .expect("fmi3InstantiateCoSimulation");
    cs3.set_int32(&[vr::roadClass], &[4]).expect("roadClass");
    cs3.set_float64(&[vr::v], &[25.0]).expect("v");
    cs3.enter_initialization_mode(None, 0.0, Some(stop))
        .expect("fmi3EnterInitializationMode");
    cs3.exit_initialization_mode()
        .expect("fmi3ExitInitializationMode");

    let import2 = import2();
    let mut cs2 = import2
        .instantiate_cs("cs2", false, false)
        .expect("fmi2Instantiate");
    cs2.set_integer(&[vr::roadClass], &[4]).expect("roadClass");
    cs2.set_real(&[vr::v], &[25.0]).expect("v");
    cs2.setup_experiment(None, 0.0, Some(stop))
        .expect("fmi2SetupExperiment");
    cs2.enter_initialization_mode()
        .expect("fmi2EnterInitializationMode");
    cs2.exit_initialization_mode()
        .expect("fmi2ExitInitializationMode");

    let mut t = 0.0;
    let (mut v3, mut v2) = ([0.0; 8], [0.0; 8]);
    while t < stop - 1e-9 {
        let (mut event, mut terminate, mut early, mut last) = (true, true, true, 0.0);
        cs3.do_step(
            t,
            h,
            true,
            &mut event,
            &mut terminate,
            &mut early,
            &mut last,
        )
        .expect("fmi3DoStep");
        assert!(!event && !terminate && !early);
        cs2.do_step(t, h, true).expect("fmi2DoStep");
        t += h;
        assert_eq!(last.to_bits(), t.to_bits(), "lastSuccessfulTime");
        cs3.get_float64(&OUTPUTS, &mut v3).expect("fmi3GetFloat64");
        cs2.get_real(&OUTPUTS, &mut v2).expect("fmi2GetReal");
        for (a, b) in v3.iter().zip(&v2) {
            assert_eq!(a.to_bits(), b.to_bits(), "t = {t}: {v3:?} vs {v2:?}");
        }
    }
    let mut level3 = [0i32];
    let mut level2 = [0i32];
    cs3.get_int32(&[vr::comfortLevel], &mut level3)
        .expect("comfortLevel");
    cs2.get_integer(&[vr::comfortLevel], &mut level2)
        .expect("comfortLevel");
    assert_eq!(level3, level2);
    assert!(v3[4] > 0.5, "a_wb = {}", v3[4]);
    cs3.terminate().expect("fmi3Terminate");
}

#[test]
fn wrong_state_and_wrong_type_are_errors() {
    let import = import3();
    let mut cs = import
        .instantiate_cs("wrong", false, false, false, false, &[])
        .expect("instantiate");
    let (mut e, mut t, mut r, mut l) = (false, false, false, 0.0);
    assert_eq!(
        cs.do_step(0.0, 0.1, true, &mut e, &mut t, &mut r, &mut l),
        Err(Fmi3Error::Error)
    );
    assert_eq!(cs.enter_step_mode(), Err(Fmi3Error::Error));
    // roadClass is an Int32 (a switch: items 1..8 only), not a Float64 or Int64
    assert_eq!(cs.set_int64(&[vr::roadClass], &[2]), Err(Fmi3Error::Error));
    assert_eq!(
        cs.set_float64(&[vr::roadClass], &[2.0]),
        Err(Fmi3Error::Error)
    );
    assert_eq!(cs.set_int32(&[vr::roadClass], &[9]), Err(Fmi3Error::Error));
    assert!(cs.set_int32(&[vr::roadClass], &[8]).is_ok());
    cs.enter_initialization_mode(None, 0.0, None)
        .expect("enter init");
    cs.exit_initialization_mode().expect("exit init");
    assert_eq!(cs.exit_initialization_mode(), Err(Fmi3Error::Error));
    assert!(
        cs.do_step(0.0, 0.1, true, &mut e, &mut t, &mut r, &mut l)
            .is_ok()
    );
    let mut time = [0.0];
    cs.get_float64(&[TIME], &mut time).expect("time");
    assert_eq!(time[0], 0.1);
}

/// Model Exchange driven by an importer-side classical RK4 with 1 ms steps over the states the
/// FMU exposes: the same right-hand side and the same steps as the FMU's own Co-Simulation
/// solver, so the mechanical states agree closely with a Co-Simulation run of the same length.
#[test]
fn model_exchange_integrated_by_the_importer_follows_co_simulation() {
    let import = import3();
    let mut me = import
        .instantiate_me("me", false, false)
        .expect("fmi3InstantiateModelExchange");
    me.set_int32(&[vr::roadClass], &[3]).expect("roadClass");
    me.enter_initialization_mode(None, 0.0, Some(2.0))
        .expect("enter init");
    me.exit_initialization_mode().expect("exit init");
    let mut flags = EventFlags::default();
    me.update_discrete_states(&mut flags)
        .expect("fmi3UpdateDiscreteStates");
    assert!(!flags.discrete_states_need_update && !flags.terminate_simulation);
    me.enter_continuous_time_mode()
        .expect("fmi3EnterContinuousTimeMode");
    let n = me.get_number_of_continuous_states().expect("nx");
    assert_eq!(n, 17);
    assert_eq!(
        me.get_number_of_event_indicators().expect("nz"),
        EVENT_INDICATORS.len()
    );
    let mut x = vec![0.0; n];
    me.get_continuous_states(&mut x).expect("states");
    let h = 1e-3;
    let mut t = 0.0;
    let deriv = |me: &mut <Fmi3Import as Fmi3Model>::InstanceME, t: f64, x: &[f64]| {
        me.set_time(t).expect("fmi3SetTime");
        me.set_continuous_states(x)
            .expect("fmi3SetContinuousStates");
        let mut dx = vec![0.0; x.len()];
        me.get_continuous_state_derivatives(&mut dx)
            .expect("fmi3GetContinuousStateDerivatives");
        dx
    };
    for _ in 0..1000 {
        let k1 = deriv(&mut me, t, &x);
        let x2: Vec<f64> = x.iter().zip(&k1).map(|(a, k)| a + 0.5 * h * k).collect();
        let k2 = deriv(&mut me, t + 0.5 * h, &x2);
        let x3: Vec<f64> = x.iter().zip(&k2).map(|(a, k)| a + 0.5 * h * k).collect();
        let k3 = deriv(&mut me, t + 0.5 * h, &x3);
        let x4: Vec<f64> = x.iter().zip(&k3).map(|(a, k)| a + h * k).collect();
        let k4 = deriv(&mut me, t + h, &x4);
        for i in 0..n {
            x[i] += h / 6.0 * (k1[i] + 2.0 * k2[i] + 2.0 * k3[i] + k4[i]);
        }
        t += h;
        me.set_time(t).expect("fmi3SetTime");
        me.set_continuous_states(&x).expect("states");
        let (mut enter, mut stop) = (true, true);
        me.completed_integrator_step(true, &mut enter, &mut stop)
            .expect("fmi3CompletedIntegratorStep");
        assert!(!enter && !stop);
    }
    let mut z = [0.0; 2];
    me.get_event_indicators(&mut z)
        .expect("fmi3GetEventIndicators");
    let mut z_vars = [0.0; 2];
    me.get_float64(&[EVENT_INDICATORS[0].1, EVENT_INDICATORS[1].1], &mut z_vars)
        .expect("indicator variables");
    assert_eq!(z, z_vars);

    let mut cs = import
        .instantiate_cs("cs", false, false, false, false, &[])
        .expect("instantiate cs");
    cs.set_int32(&[vr::roadClass], &[3]).expect("roadClass");
    cs.enter_initialization_mode(None, 0.0, Some(2.0))
        .expect("enter init");
    cs.exit_initialization_mode().expect("exit init");
    let (mut e, mut s, mut r, mut l) = (false, false, false, 0.0);
    cs.do_step(0.0, 1.0, true, &mut e, &mut s, &mut r, &mut l)
        .expect("do step");
    let mut reference = [0.0; 4];
    cs.get_float64(&[vr::z_s, vr::vz_s, vr::z_u, vr::vz_u], &mut reference)
        .expect("states");
    for (i, (a, b)) in x.iter().zip(&reference).enumerate() {
        let scale = b.abs().max(1e-3);
        assert!((a - b).abs() <= 1e-6 * scale, "state {i}: ME {a} vs CS {b}");
    }
}
