//! Integration tests that drive the packaged FMU through an independent FMI 2.0 importer,
//! the `fmi` crate: they load `target/fmu/QuarterCarAirSuspension.fmu` (or `$QCAR_FMU`),
//! `dlopen` its binary and call only the exported `fmi2*` functions, as a simulation tool
//! would. Nothing here calls the crate's Rust internals; from the crate only the generated
//! variable table (value references, GUID, XML text) is used, to name the variables.
//!
//! The FMU under test is `$QCAR_FMU` if set (the test command passes the one it packaged);
//! otherwise the test packages the cdylib cargo has just built for it with the crate's own
//! `package-fmu` binary, so plain `cargo test` works on a fresh clone.

mod common;

use std::path::PathBuf;

use fmi::fmi2::import::Fmi2Import;
use fmi::fmi2::instance::{CoSimulation, Common, InstanceCS};
use fmi::traits::{FmiImport, FmiStatus};
use quarter_car_air_suspension::model_description::vr;
use quarter_car_air_suspension::model_description::{
    BaseType, Causality, GUID, MODEL_DESCRIPTION_XML, VARIABLES,
};

/// The error side of an FMI 2.0 status (fmi2Discard, fmi2Error, fmi2Fatal).
type Fmi2Error = fmi::fmi2::Fmi2Error;

/// Communication step of most tests (the default experiment's stepSize).
const H: f64 = 0.005;

fn fmu_path() -> PathBuf {
    match std::env::var_os("QCAR_FMU") {
        Some(p) => PathBuf::from(p),
        None => common::packaged_fmu_dir().join("QuarterCarAirSuspension.fmu"),
    }
}

/// Unpacks the FMU into a fresh temporary directory (removed when the import is dropped).
fn import() -> Fmi2Import {
    let path = fmu_path();
    assert!(
        path.is_file(),
        "the FMU {} does not exist (QCAR_FMU names a missing file?)",
        path.display()
    );
    fmi::import::from_path::<Fmi2Import>(&path)
        .unwrap_or_else(|e| panic!("the fmi crate cannot import {}: {e}", path.display()))
}

/// Value references and names of all Real outputs, in table order.
fn real_outputs() -> Vec<(&'static str, u32)> {
    VARIABLES
        .iter()
        .filter(|v| v.base_type == BaseType::Real && v.causality == Causality::Output)
        .map(|v| (v.name, v.value_reference))
        .collect()
}

/// Every output of the FMU at one communication point.
#[derive(Debug, Clone)]
struct Outputs {
    time: f64,
    reals: Vec<(&'static str, f64)>,
    comfort_level: i32,
    contact: bool,
}

impl Outputs {
    fn get(&self, name: &str) -> f64 {
        self.reals
            .iter()
            .find(|(n, _)| *n == name)
            .map(|&(_, v)| v)
            .unwrap_or_else(|| panic!("{name} is not a Real output"))
    }

    /// Panics unless `self` and `other` are identical bit for bit.
    fn assert_bitwise_eq(&self, other: &Outputs, context: &str) {
        assert_eq!(
            self.time.to_bits(),
            other.time.to_bits(),
            "{context}: time {} != {}",
            self.time,
            other.time
        );
        assert_eq!(self.reals.len(), other.reals.len(), "{context}");
        for (&(name, a), &(other_name, b)) in self.reals.iter().zip(&other.reals) {
            assert_eq!(name, other_name, "{context}");
            assert_eq!(
                a.to_bits(),
                b.to_bits(),
                "{context}: {name} differs: {a:e} != {b:e}"
            );
        }
        assert_eq!(
            self.comfort_level, other.comfort_level,
            "{context}: comfortLevel differs"
        );
        assert_eq!(self.contact, other.contact, "{context}: contact differs");
    }
}

/// A Co-Simulation instance with the importer's clock.
struct Cs {
    inst: InstanceCS,
    t: f64,
}

impl Cs {
    /// Instantiates, lets `configure` set parameters (state Instantiated), then runs
    /// fmi2SetupExperiment(0, stop), fmi2EnterInitializationMode and fmi2ExitInitializationMode.
    fn start(
        import: &Fmi2Import,
        name: &str,
        stop: f64,
        configure: impl FnOnce(&mut InstanceCS),
    ) -> Cs {
        let mut inst = import
            .instantiate_cs(name, false, false)
            .unwrap_or_else(|e| panic!("fmi2Instantiate({name}) failed: {e}"));
        configure(&mut inst);
        inst.setup_experiment(None, 0.0, Some(stop))
            .expect("fmi2SetupExperiment");
        inst.enter_initialization_mode()
            .expect("fmi2EnterInitializationMode");
        inst.exit_initialization_mode()
            .expect("fmi2ExitInitializationMode");
        Cs { inst, t: 0.0 }
    }

    fn step(&mut self, h: f64) {
        let t = self.t;
        self.inst
            .do_step(t, h, true)
            .unwrap_or_else(|e| panic!("fmi2DoStep(t = {t}, h = {h}) failed: {e:?}"));
        // The same floating-point operation as the FMU's `current + h`, so the clocks agree.
        self.t = t + h;
    }

    /// Steps with `h` until `t_end` (rounded to a whole number of steps).
    fn run_to(&mut self, t_end: f64, h: f64) {
        let n = ((t_end - self.t) / h).round();
        assert!(n >= 0.0, "run_to({t_end}) from t = {}", self.t);
        for _ in 0..n as usize {
            self.step(h);
        }
    }

    fn real(&mut self, vr: u32) -> f64 {
        let mut value = [f64::NAN];
        self.inst
            .get_real(&[vr], &mut value)
            .unwrap_or_else(|e| panic!("fmi2GetReal({vr}) failed: {e:?}"));
        value[0]
    }

    fn integer(&mut self, vr: u32) -> i32 {
        let mut value = [i32::MIN];
        self.inst
            .get_integer(&[vr], &mut value)
            .unwrap_or_else(|e| panic!("fmi2GetInteger({vr}) failed: {e:?}"));
        value[0]
    }

    fn boolean(&mut self, vr: u32) -> bool {
        let mut value = [-1];
        self.inst
            .get_boolean(&[vr], &mut value)
            .unwrap_or_else(|e| panic!("fmi2GetBoolean({vr}) failed: {e:?}"));
        assert!(
            value[0] == 0 || value[0] == 1,
            "fmi2GetBoolean({vr}) wrote {}",
            value[0]
        );
        value[0] != 0
    }

    fn outputs(&mut self) -> Outputs {
        let vars = real_outputs();
        let vrs: Vec<u32> = vars.iter().map(|&(_, vr)| vr).collect();
        let mut values = vec![f64::NAN; vrs.len()];
        self.inst
            .get_real(&vrs, &mut values)
            .expect("fmi2GetReal(all Real outputs)");
        Outputs {
            time: self.t,
            reals: vars.iter().map(|&(n, _)| n).zip(values).collect(),
            comfort_level: self.integer(vr::comfortLevel),
            contact: self.boolean(vr::contact),
        }
    }
}

fn set_real(inst: &mut InstanceCS, vr: u32, value: f64) {
    inst.set_real(&[vr], &[value])
        .unwrap_or_else(|e| panic!("fmi2SetReal({vr}, {value}) failed: {e:?}"));
}

fn set_integer(inst: &mut InstanceCS, vr: u32, value: i32) {
    inst.set_integer(&[vr], &[value])
        .unwrap_or_else(|e| panic!("fmi2SetInteger({vr}, {value}) failed: {e:?}"));
}

/// The comfort band of ISO 2631-1 Annex C as documented in the ComfortLevel type.
fn expected_comfort_level(a_wb: f64) -> i32 {
    [0.315, 0.63, 1.0, 1.6, 2.5]
        .iter()
        .take_while(|&&limit| a_wb >= limit)
        .count() as i32
        + 1
}

#[test]
fn model_description_and_platform_match_the_crate() {
    let import = import();
    let md = import.model_description();
    assert_eq!(
        md.guid, GUID,
        "the FMU's GUID differs from the crate's: the packaged FMU is stale, run scripts/build_fmu.sh"
    );
    assert_eq!(md.fmi_version, "2.0");
    assert_eq!(md.model_name, "QuarterCarAirSuspension");
    let cs = md
        .co_simulation
        .as_ref()
        .expect("the FMU declares no CoSimulation interface");
    assert_eq!(cs.model_identifier, "QuarterCarAirSuspension");
    let me = md
        .model_exchange
        .as_ref()
        .expect("the FMU declares no ModelExchange interface");
    assert_eq!(
        me.model_identifier, cs.model_identifier,
        "one binary for ME and CS"
    );

    // The archive carries exactly the text compiled into the binary.
    let xml = std::fs::read_to_string(import.archive_path().join("modelDescription.xml"))
        .expect("modelDescription.xml in the archive");
    assert_eq!(
        xml, MODEL_DESCRIPTION_XML,
        "modelDescription.xml of the FMU"
    );

    // The importer sees the same variables as the generated table.
    let vars: Vec<_> = md.get_model_variables().collect();
    assert_eq!(vars.len(), VARIABLES.len());
    for (sv, row) in vars.iter().zip(VARIABLES) {
        assert_eq!(sv.name, row.name);
        assert_eq!(sv.value_reference, row.value_reference, "{}", row.name);
    }
    let de = md.default_experiment.as_ref().expect("DefaultExperiment");
    assert_eq!(de.start_time, Some(0.0));
    assert_eq!(de.stop_time, Some(200.0));
    assert_eq!(de.step_size, Some(0.005));

    let inst = import
        .instantiate_cs("platform", false, false)
        .expect("fmi2Instantiate");
    assert_eq!(Common::get_version(&inst), "2.0");
    assert_eq!(inst.get_types_platform(), "default");
}

#[test]
fn twenty_seconds_on_the_default_road_give_finite_comfort_and_dlc() {
    let import = import();
    let mut sim = Cs::start(&import, "default-road", 20.0, |_| {});
    let at_start = sim.outputs();
    assert_eq!(
        at_start.get("a_wb"),
        0.0,
        "a_wb before the evaluation window"
    );
    assert_eq!(at_start.get("DLC"), 0.0, "DLC before the evaluation window");
    assert_eq!(at_start.comfort_level, 1);

    sim.run_to(20.0, 0.001);
    let out = sim.outputs();
    for &(name, value) in &out.reals {
        assert!(value.is_finite(), "{name} = {value} at t = 20 s");
    }
    let a_wb = out.get("a_wb");
    let dlc = out.get("DLC");
    assert!(a_wb > 0.0 && a_wb.is_finite(), "a_wb = {a_wb}");
    assert!(dlc > 0.0 && dlc.is_finite(), "DLC = {dlc}");
    assert!(
        (1..=6).contains(&out.comfort_level),
        "comfortLevel = {}",
        out.comfort_level
    );
    assert_eq!(
        out.comfort_level,
        expected_comfort_level(a_wb),
        "comfortLevel for a_wb = {a_wb}"
    );
    // Window: evaluationStart = 10 s to 20 s; x = v t with v = 20 m/s.
    let window = out.get("evaluationTime");
    assert!((window - 10.0).abs() < 1e-6, "evaluationTime = {window}");
    let x = out.get("x");
    assert!((x - 400.0).abs() < 1e-6, "x = {x}");
    // DLC is F_t_rms / F_s.
    let f_s = sim.real(vr::F_s);
    let f_t_rms = out.get("F_t_rms");
    assert!(
        (dlc - f_t_rms / f_s).abs() <= 1e-12 * dlc,
        "DLC = {dlc}, F_t_rms / F_s = {}",
        f_t_rms / f_s
    );
    sim.inst.terminate().expect("fmi2Terminate");
}

#[test]
fn restoring_an_fmu_state_repeats_the_run_bit_for_bit() {
    let import = import();
    let mut sim = Cs::start(&import, "state", 20.0, |inst| {
        // Open the evaluation window early so the statistics are not trivially zero at 10 s.
        set_real(inst, vr::evaluationStart, 2.0);
    });
    sim.run_to(5.0, H);
    let at_5 = sim.outputs();
    // The FMU's own clock (it may differ from ours by rounding, e.g. at window boundaries).
    let fmu_time_at_5 = sim
        .inst
        .last_successful_time()
        .expect("fmi2GetRealStatus(fmi2LastSuccessfulTime)");
    assert!(
        (fmu_time_at_5 - 5.0).abs() < 1e-9,
        "FMU time {fmu_time_at_5}"
    );
    let state = sim
        .inst
        .get_fmu_state()
        .expect("fmi2GetFMUstate at t = 5 s");

    sim.run_to(10.0, H);
    let first = sim.outputs();
    assert!(first.get("a_wb") > 0.0, "a_wb = {}", first.get("a_wb"));
    assert!(first.get("DLC") > 0.0, "DLC = {}", first.get("DLC"));

    sim.inst
        .set_fmu_state(&state)
        .ok()
        .expect("fmi2SetFMUstate back to t = 5 s");
    sim.t = at_5.time;
    let last_time = sim
        .inst
        .last_successful_time()
        .expect("fmi2GetRealStatus(fmi2LastSuccessfulTime)");
    assert_eq!(
        last_time.to_bits(),
        fmu_time_at_5.to_bits(),
        "the FMU's time after fmi2SetFMUstate: {last_time}, when the state was taken: {fmu_time_at_5}"
    );
    sim.outputs()
        .assert_bitwise_eq(&at_5, "outputs right after fmi2SetFMUstate");

    sim.run_to(10.0, H);
    sim.outputs()
        .assert_bitwise_eq(&first, "t = 10 s after restoring the state of t = 5 s");

    // The snapshot is not consumed: a second restore works too.
    sim.inst
        .set_fmu_state(&state)
        .ok()
        .expect("second fmi2SetFMUstate");
    sim.t = at_5.time;
    sim.run_to(10.0, H);
    sim.outputs()
        .assert_bitwise_eq(&first, "t = 10 s after the second restore");
}

#[test]
fn state_serialization_follows_the_declared_capability() {
    let import = import();
    let declared = import
        .model_description()
        .co_simulation
        .as_ref()
        .and_then(|cs| cs.can_serialize_fmu_state)
        .unwrap_or(false);
    let mut sim = Cs::start(&import, "serialize", 5.0, |_| {});
    sim.run_to(1.0, H);
    let state = sim.inst.get_fmu_state().expect("fmi2GetFMUstate");
    let at_1 = sim.outputs();
    match sim.inst.serialize_fmu_state(&state) {
        Ok(bytes) => {
            assert!(
                declared,
                "serialization works but canSerializeFMUstate is not true"
            );
            sim.run_to(2.0, H);
            let at_2 = sim.outputs();
            let restored = sim
                .inst
                .deserialize_fmu_state(&bytes)
                .expect("fmi2DeSerializeFMUstate");
            sim.inst
                .set_fmu_state(&restored)
                .ok()
                .expect("fmi2SetFMUstate of a deserialized state");
            sim.t = at_1.time;
            sim.outputs()
                .assert_bitwise_eq(&at_1, "after restoring a deserialized state");
            sim.run_to(2.0, H);
            sim.outputs()
                .assert_bitwise_eq(&at_2, "t = 2 s from a deserialized state");
        }
        Err(e) => {
            assert!(
                !declared,
                "canSerializeFMUstate is true but serialization fails: {e:?}"
            );
            assert!(matches!(e, Fmi2Error::Error), "{e:?}");
            // The refused call did not harm the instance.
            sim.run_to(2.0, H);
            assert!(sim.real(vr::z_s).is_finite());
        }
    }
}

#[test]
fn fixed_parameters_are_refused_after_initialization() {
    let import = import();
    let configure = |inst: &mut InstanceCS| set_real(inst, vr::evaluationStart, 0.5);
    let mut reference = Cs::start(&import, "reference", 3.0, configure);
    let mut sim = Cs::start(&import, "refused", 3.0, configure);

    let assert_refused = |result: Result<_, Fmi2Error>, what: &str| match result {
        Err(Fmi2Error::Error) => {}
        other => panic!("{what} after initialization returned {other:?}, expected fmi2Error"),
    };
    // Right after fmi2ExitInitializationMode ...
    assert_refused(sim.inst.set_real(&[vr::m_s], &[5000.0]), "setting m_s");
    sim.run_to(1.0, H);
    reference.run_to(1.0, H);
    // ... and in the middle of the run.
    assert_refused(sim.inst.set_real(&[vr::v], &[30.0]), "setting v");
    assert_refused(
        sim.inst
            .set_real(&[vr::q_in, vr::maxSolverStep], &[0.0, 0.0005]),
        "setting q_in and maxSolverStep together",
    );
    assert_refused(
        sim.inst.set_integer(&[vr::roadSource], &[2]),
        "setting roadSource",
    );
    assert_refused(
        sim.inst.set_integer(&[vr::roadSeed], &[7]),
        "setting roadSeed",
    );
    assert_refused(
        sim.inst.set_boolean(&[vr::levelling], &[1]),
        "setting levelling",
    );
    assert_refused(
        sim.inst.set_real(&[vr::a_wb], &[1.0]),
        "setting output a_wb",
    );
    assert_refused(
        sim.inst.set_real(&[vr::F_s], &[1.0]),
        "setting calculated parameter F_s",
    );

    // The refused calls had no effect ...
    assert_eq!(sim.real(vr::m_s), 4871.0);
    assert_eq!(sim.real(vr::v), 20.0);
    assert_eq!(sim.real(vr::maxSolverStep), 0.001);
    assert_eq!(sim.integer(vr::roadSource), 1);
    assert_eq!(sim.integer(vr::roadSeed), 1);
    assert!(!sim.boolean(vr::levelling));
    // ... and the instance steps on exactly like one that never saw them.
    sim.run_to(3.0, H);
    reference.run_to(3.0, H);
    let out = sim.outputs();
    assert!(out.get("a_wb") > 0.0);
    out.assert_bitwise_eq(&reference.outputs(), "run with refused sets vs. reference");
}

#[test]
fn external_flat_road_keeps_the_car_in_static_equilibrium() {
    let import = import();
    let mut sim = Cs::start(&import, "flat", 10.0, |inst| {
        set_integer(inst, vr::roadSource, 2);
        set_real(inst, vr::evaluationStart, 0.0);
    });
    let zero = [
        vr::z_s,
        vr::z_u,
        vr::vz_s,
        vr::vz_u,
        vr::a_s,
        vr::a_u,
        vr::z_susp,
        vr::F_t,
        vr::q,
        vr::dq,
        vr::a_w,
    ];
    let check = |sim: &mut Cs| {
        for &r in &zero {
            let value = sim.real(r);
            assert!(
                value == 0.0,
                "{} = {value:e} at t = {} s on a flat road (expected exactly 0)",
                VARIABLES
                    .iter()
                    .find(|v| v.base_type == BaseType::Real && v.value_reference == r)
                    .map_or("?", |v| v.name),
                sim.t
            );
        }
        assert!(sim.boolean(vr::contact), "contact at t = {} s", sim.t);
    };
    check(&mut sim);
    for _ in 0..10 {
        let t_end = sim.t + 1.0;
        sim.run_to(t_end, H);
        check(&mut sim);
    }
    let out = sim.outputs();
    assert_eq!(out.get("a_wb"), 0.0, "a_wb");
    assert_eq!(out.get("DLC"), 0.0, "DLC");
    assert_eq!(out.get("liftOffFraction"), 0.0, "liftOffFraction");
    assert_eq!(out.comfort_level, 1);
    let window = out.get("evaluationTime");
    assert!((window - 10.0).abs() < 1e-6, "evaluationTime = {window}");
}

#[test]
fn external_road_step_lifts_the_whole_car_and_the_tyre_force_decays() {
    let import = import();
    let mut sim = Cs::start(&import, "road-step", 30.0, |inst| {
        set_integer(inst, vr::roadSource, 2);
    });
    let k_t = sim.real(vr::k_t);
    assert_eq!(sim.real(vr::F_t), 0.0);

    // A 1 cm road step at t = 0: F_t feeds through from q_in at once (tyre compressed by 1 cm).
    let step = 0.01;
    set_real(&mut sim.inst, vr::q_in, step);
    assert_eq!(sim.real(vr::q), step, "q follows q_in");
    let f_t0 = sim.real(vr::F_t);
    assert!(
        (f_t0 - k_t * step).abs() <= 1e-9 * k_t * step,
        "F_t right after the step = {f_t0}, expected k_t q_in = {}",
        k_t * step
    );

    let mut peak_body = 0.0_f64;
    let mut min_f_t = f64::INFINITY;
    for _ in 0..30 {
        let t_end = sim.t + 1.0;
        sim.run_to(t_end, H);
        peak_body = peak_body.max(sim.real(vr::z_s));
        min_f_t = min_f_t.min(sim.real(vr::F_t));
    }
    assert!(peak_body > 0.0, "the body never moved up");
    assert!(min_f_t.is_finite());

    let out = sim.outputs();
    let (z_s, z_u, f_t) = (out.get("z_s"), out.get("z_u"), out.get("F_t"));
    assert!(
        (z_s - step).abs() < 1e-9,
        "z_s = {z_s} after 30 s, expected {step}"
    );
    assert!(
        (z_u - step).abs() < 1e-9,
        "z_u = {z_u} after 30 s, expected {step}"
    );
    assert!(
        out.get("z_susp").abs() < 1e-9,
        "z_susp = {}",
        out.get("z_susp")
    );
    assert!(f_t.abs() < 1e-3, "F_t = {f_t} N after 30 s, expected 0");
    for name in ["vz_s", "vz_u", "a_s", "a_u"] {
        assert!(out.get(name).abs() < 1e-6, "{name} = {}", out.get(name));
    }
    assert!(out.contact, "contact after 30 s");
}

#[test]
fn two_instances_in_one_process_are_independent() {
    let import = import();
    let configure = |speed: f64| {
        move |inst: &mut InstanceCS| {
            set_real(inst, vr::v, speed);
            set_real(inst, vr::evaluationStart, 1.0);
        }
    };
    let (stop, speeds) = (6.0, [10.0, 25.0]);

    // Interleaved: both instances live in the same loaded library and step alternately.
    let mut slow = Cs::start(&import, "slow", stop, configure(speeds[0]));
    let mut fast = Cs::start(&import, "fast", stop, configure(speeds[1]));
    let n = (stop / H).round() as usize;
    for _ in 0..n {
        slow.step(H);
        fast.step(H);
    }
    let interleaved = [slow.outputs(), fast.outputs()];
    drop((slow, fast));

    let (a_slow, a_fast) = (interleaved[0].get("a_wb"), interleaved[1].get("a_wb"));
    assert!(a_slow > 0.0 && a_fast > 0.0, "a_wb = {a_slow}, {a_fast}");
    assert_ne!(a_slow, a_fast, "a_wb at v = 10 and v = 25 m/s must differ");
    assert!(
        (interleaved[0].get("x") - speeds[0] * stop).abs() < 1e-6
            && (interleaved[1].get("x") - speeds[1] * stop).abs() < 1e-6,
        "x = {}, {}",
        interleaved[0].get("x"),
        interleaved[1].get("x")
    );

    // Each alone gives exactly what it gave next to the other.
    for (speed, expected) in speeds.iter().zip(&interleaved) {
        let mut alone = Cs::start(&import, "alone", stop, configure(*speed));
        alone.run_to(stop, H);
        alone
            .outputs()
            .assert_bitwise_eq(expected, &format!("v = {speed} m/s alone vs. interleaved"));
    }
}
