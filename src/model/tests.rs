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
    assert!(
        e.contains("m_s") && e.contains("allowed (0, 1000000]"),
        "{e}"
    );
    let mut m = Model::new();
    m.variables.parameters.v = 40.0;
    let e = m.initialize().unwrap_err().to_string();
    assert!(e.contains("sample-rate limit"), "{e}");
}

/// Runs `m` for `duration` s in communication steps of `comm`.
fn run_checked(m: &mut Model, duration: f64, comm: f64) -> Result<(), ModelError> {
    let steps = (duration / comm).round() as usize;
    for _ in 0..steps {
        m.do_step(comm)?;
    }
    Ok(())
}

/// The statistics a study reads, and whether they agree with a reference to 0.1 %.
fn statistics(m: &Model) -> [(&'static str, f64); 6] {
    let o = &m.variables.outputs;
    [
        ("a_wb", o.a_wb),
        ("F_t_rms", o.F_t_rms),
        ("z_susp_rms", o.z_susp_rms),
        ("VDV", o.VDV),
        ("MTVV", o.MTVV),
        ("liftOffFraction", o.liftOffFraction),
    ]
}

/// Relative error of each statistic against the reference (lift-off fraction: absolute).
fn errors(m: &Model, reference: &Model) -> Vec<(&'static str, f64)> {
    statistics(m)
        .iter()
        .zip(statistics(reference))
        .map(|(&(name, a), (_, b))| {
            let e = if name == "liftOffFraction" {
                (a - b).abs()
            } else {
                (a - b).abs() / b.abs().max(1e-300)
            };
            (name, if a == b { 0.0 } else { e })
        })
        .collect()
}

/// The same model with a quarter of its substep: the converged reference.
fn reference_of(m: &Model) -> Model {
    let mut r = m.clone();
    let mut cfg = (**r.config.as_ref().unwrap()).clone();
    cfg.substep /= 4.0;
    cfg.k_air_limit = f64::INFINITY;
    r.config = Some(std::sync::Arc::new(cfg));
    r
}

/// What a run over `duration` gives: the chosen substep and the errors against the reference,
/// or the error that refused or discarded it.
type Converged = (f64, Vec<(&'static str, f64)>);

fn converge(mut m: Model, duration: f64) -> Result<Converged, ModelError> {
    m.variables.parameters.evaluationStart = duration / 5.0;
    m.setup_experiment(0.0, Some(duration));
    m.initialize()?;
    let mut reference = reference_of(&m);
    let comm = duration / 50.0;
    run_checked(&mut m, duration, comm)?;
    run_checked(&mut reference, duration, comm).expect("the reference runs where the model did");
    Ok((m.substep().unwrap(), errors(&m, &reference)))
}

/// The stiff in-range parameters of issue 13: each is converged to 0.1 % against a quarter of
/// its substep, or refused at initialization with the reason and the step it would need.
#[test]
fn stiff_parameters_are_converged_or_refused() {
    type Edit = fn(&mut crate::model_description::Parameters);
    let cases: [(&str, Edit); 8] = [
        ("c_t = 1e5 (max)", |p| p.c_t = 1e5),
        ("k_t = 1e8 (max)", |p| p.k_t = 1e8),
        ("k_t = 1e8 glued", |p| {
            p.k_t = 1e8;
            p.tyreLiftOff = false
        }),
        ("k_t = 1e8, c_t = 0, c = 0", |p| {
            p.k_t = 1e8;
            p.c_t = 0.0;
            p.c = 0.0
        }),
        ("k_t = 1e8, c_t = 1e5", |p| {
            p.k_t = 1e8;
            p.c_t = 1e5
        }),
        ("c = 1e7", |p| p.c = 1e7),
        ("m_u = 0.1", |p| p.m_u = 0.1),
        ("p_0 = 1e8", |p| p.p_0 = 1e8),
    ];
    let mut failures = Vec::new();
    for (name, edit) in cases {
        let mut m = Model::new();
        m.variables.parameters.roadHarmonics = 500;
        m.variables.parameters.roadClass = crate::model_description::RoadClass::D;
        edit(&mut m.variables.parameters);
        match converge(m, 2.0) {
            Ok((h, errors)) => {
                eprintln!("{name}: substep {h:.3e} s, errors {errors:?}");
                for (stat, e) in errors {
                    if e > 1e-3 {
                        failures.push(format!("{name}: {stat} is {e:.2e} off at h = {h:e}"));
                    }
                }
            }
            Err(ModelError::InvalidParameters(message)) => {
                eprintln!("{name}: refused: {message}");
                assert!(
                    (message.contains("stiff parameters") && message.contains("h <="))
                        || message.contains("chaotic"),
                    "{message}"
                );
            }
            Err(e) => panic!("{name}: {e}"),
        }
    }
    assert!(failures.is_empty(), "{failures:#?}");
}

/// The open corner of issue 13: a stiff tyre with lift-off on a rough road, where the wheel
/// bounces. Its impacts can need a far smaller substep than the car's modes (class D, k_t =
/// 1e8 N/m was 0.17 % off at fmi2OK), and its motion can be chaotic. Across ISO 8608 classes D
/// to F and tyres from a stiff real one to the declared maximum, each case is converged to
/// 0.1 % over its whole window against a quarter of its substep, or refused at initialization
/// with the reason (chaotic motion, or the step the impacts would need), or a Discard (a bag
/// that collapses). The sweep must meet each outcome of the bouncing-wheel check: a substep
/// that stands, one the check lowered, and a refusal.
#[test]
fn bouncing_stiff_tyres_on_rough_roads_are_converged_or_refused() {
    use crate::model_description::RoadClass;
    let duration = 4.0;
    let (mut lowered, mut stood, mut refused) = (0, 0, 0);
    let mut failures = Vec::new();
    for class in [RoadClass::D, RoadClass::E, RoadClass::F] {
        for k_t in [1e7, 2e7, 1e8] {
            for c_t in [0.0, 2414.0] {
                let name = format!("class {}, k_t = {k_t:e}, c_t = {c_t}", class.name());
                let mut m = Model::new();
                let p = &mut m.variables.parameters;
                (p.roadClass, p.roadHarmonics, p.k_t, p.c_t) = (class, 500, k_t, c_t);
                p.evaluationStart = duration / 5.0;
                m.setup_experiment(0.0, Some(duration));
                let notes = match m.initialize() {
                    Ok(notes) => notes,
                    Err(ModelError::InvalidParameters(message)) => {
                        assert!(
                            message.contains("chaotic")
                                || (message.contains("stiff parameters")
                                    && message.contains("h <=")),
                            "{name}: {message}"
                        );
                        refused += 1;
                        continue;
                    }
                    Err(e) => panic!("{name}: {e}"),
                };
                if notes
                    .iter()
                    .any(|n| n.contains("impacts need a smaller substep"))
                {
                    lowered += 1;
                } else if notes.iter().any(|n| n.contains("h stands")) {
                    stood += 1;
                }
                let mut reference = reference_of(&m);
                match run_checked(&mut m, duration, duration / 50.0) {
                    Ok(()) => {}
                    Err(ModelError::Discard { .. }) => continue,
                    Err(e) => panic!("{name}: {e}"),
                }
                run_checked(&mut reference, duration, duration / 50.0)
                    .expect("the reference runs where the model did");
                for (stat, e) in errors(&m, &reference) {
                    if e > 1e-3 {
                        failures.push(format!(
                            "{name}: {stat} is {e:.2e} off at h = {:e}",
                            m.substep().unwrap()
                        ));
                    }
                }
            }
        }
    }
    assert!(failures.is_empty(), "{failures:#?}");
    assert!(
        lowered > 0 && stood > 0 && refused > 0,
        "lowered {lowered}, stood {stood}, refused {refused}"
    );
}

#[test]
fn unstable_equilibrium_is_refused() {
    let mut m = Model::new();
    m.variables.parameters.beta = -5.0;
    let e = m.initialize().unwrap_err().to_string();
    assert!(
        e.contains("unstable static equilibrium") && e.contains("k_air0"),
        "{e}"
    );
}

#[test]
fn a_step_that_would_run_for_ever_is_refused_before_any_work() {
    let mut m = Model::new();
    m.setup_experiment(0.0, None);
    m.initialize().unwrap();
    for h in [1e300, 1e5] {
        match m.do_step_at(0.0, h) {
            Err(ModelError::InvalidCall(message)) => {
                assert!(message.contains("split the step"), "{message}")
            }
            other => panic!("{other:?}"),
        }
        assert_eq!(m.time(), 0.0);
    }
    // A point that is not the FMU's time is refused; the FMU's own time works.
    let e = m.do_step_at(0.0009, 0.001).unwrap_err().to_string();
    assert!(e.contains("does not match the FMU's time"), "{e}");
    m.do_step_at(0.0, 0.001).unwrap();
    m.do_step_at(0.001 + 1e-9, 0.001).unwrap();
}

/// The same experiment at a Unix-epoch start time gives the same numbers, bit for bit; a start
/// time where a double no longer resolves the substep is refused.
#[test]
fn results_do_not_depend_on_the_start_time() {
    let run = |start: f64| {
        let mut m = Model::new();
        m.variables.parameters.evaluationStart = 0.5;
        m.setup_experiment(start, Some(start + 3.0));
        m.initialize().unwrap();
        // As a master computes its points: start + n h.
        for n in 0..600 {
            let t = start + n as f64 * 0.005;
            let next = start + (n + 1) as f64 * 0.005;
            m.do_step_at(t, next - t).unwrap();
        }
        (m.variables.outputs.clone(), m.time() - start)
    };
    let (at_zero, elapsed_zero) = run(0.0);
    let (at_epoch, elapsed_epoch) = run(1.7e9);
    assert_eq!(at_zero, at_epoch);
    assert!((elapsed_zero - 3.0).abs() < 1e-12 && (elapsed_epoch - 3.0).abs() < 1e-6);
    let mut m = Model::new();
    m.setup_experiment(1e15, None);
    let e = m.initialize().unwrap_err().to_string();
    assert!(
        e.contains("startTime = 1e15 s cannot be represented"),
        "{e}"
    );
}

#[test]
fn linear_spring_past_zero_pressure_is_a_discard() {
    let mut m = Model::new();
    let p = &mut m.variables.parameters;
    p.roadSource = RoadSource::External;
    p.tyreLiftOff = false;
    p.airSpring = AirSpringModel::Linear;
    p.c = 0.0;
    m.setup_experiment(0.0, None);
    m.initialize().unwrap();
    // The road drops 1 m: the glued wheel follows and the linear spring extends past
    // V_0 / (n alpha) = 0.26 m, where its pressure would be negative.
    m.variables.inputs.q_in = -1.0;
    let outcome = (0..200).try_for_each(|_| m.do_step(0.01).map(|_| ()));
    match outcome {
        Err(ModelError::Discard { message, .. }) => {
            assert!(message.contains("absolute pressure"), "{message}")
        }
        other => panic!("{other:?}"),
    }
    assert!(m.variables.outputs.p_e > 0.0);
}

/// The largest in-range values give finite outputs and calculated parameters, or are refused
/// with a reason.
#[test]
fn extreme_in_range_values_are_finite_or_refused() {
    for info in VARIABLES.iter().filter(|i| {
        i.base_type == BaseType::Real
            && i.causality == crate::model_description::Causality::Parameter
    }) {
        let included = |b: std::ops::Bound<f64>| match b {
            std::ops::Bound::Included(v) => Some(v),
            _ => None,
        };
        for value in [included(info.min), included(info.max)]
            .into_iter()
            .flatten()
        {
            let mut m = Model::new();
            m.variables.parameters.roadHarmonics = 200;
            assert!(m.variables.restore_real(info.value_reference, value));
            m.setup_experiment(0.0, Some(1.0));
            match m.initialize() {
                Err(ModelError::InvalidParameters(message)) => {
                    assert!(!message.is_empty());
                    continue;
                }
                Err(e) => panic!("{} = {value}: {e}", info.name),
                Ok(_) => {}
            }
            let result = run_checked(&mut m, 0.2, 0.05);
            assert!(
                matches!(result, Ok(()) | Err(ModelError::Discard { .. })),
                "{} = {value}: {result:?}",
                info.name
            );
            for out in VARIABLES.iter().filter(|i| i.base_type == BaseType::Real) {
                let v = m.variables.get_real(out.value_reference).unwrap();
                assert!(v.is_finite(), "{} = {value}: {} = {v}", info.name, out.name);
            }
        }
    }
}

mod snapshots {
    use super::*;
    use crate::state_format::{Fields, Value};

    fn saved() -> Fields {
        let mut m = Model::new();
        m.variables.parameters.roadHarmonics = 200;
        m.setup_experiment(0.0, Some(2.0));
        m.initialize().unwrap();
        run_checked(&mut m, 0.3, 0.01).unwrap();
        Fields(m.state_fields().into_iter().collect())
    }

    fn edited(name: &str, value: Value) -> String {
        let mut f = saved();
        f.0.insert(name.into(), value);
        match Model::from_state_fields(&f) {
            Err(e) => e.to_string(),
            Ok(_) => panic!("{name} edited was accepted"),
        }
    }

    #[test]
    fn a_restored_state_continues_bit_for_bit() {
        let f = saved();
        let mut a = Model::from_state_fields(&f).unwrap();
        let mut b = Model::from_state_fields(&f).unwrap();
        run_checked(&mut a, 0.2, 0.01).unwrap();
        run_checked(&mut b, 0.2, 0.01).unwrap();
        assert_eq!(a.variables, b.variables);
    }

    /// The uninterrupted model and the one restored from its state give the same numbers: the
    /// state carries the exponential integrator's end spring (`sim.end_spring`), which the
    /// corrector carried to the end to first order and so equals the law only to rounding.
    #[test]
    fn a_restored_state_continues_as_the_saved_model() {
        let mut m = Model::new();
        m.variables.parameters.roadHarmonics = 200;
        m.setup_experiment(0.0, Some(2.0));
        m.initialize().unwrap();
        run_checked(&mut m, 0.3, 0.01).unwrap();
        let f = Fields(m.state_fields().into_iter().collect());
        assert!(f.0.contains_key("sim.end_spring"));
        let mut restored = Model::from_state_fields(&f).unwrap();
        run_checked(&mut m, 0.2, 0.01).unwrap();
        run_checked(&mut restored, 0.2, 0.01).unwrap();
        assert_eq!(m.variables, restored.variables);
        // A state without the field (written before it existed) restores too, from the law.
        let mut old = Fields(f.0.clone());
        old.0.remove("sim.end_spring");
        assert!(Model::from_state_fields(&old).is_ok());
    }

    #[test]
    fn an_end_spring_that_is_not_the_law_at_the_stroke_is_refused() {
        let Some(Value::Reals(spring)) = saved().0.get("sim.end_spring").cloned() else {
            panic!("no sim.end_spring");
        };
        for (i, factor) in [(0, 1.0 + 1e-6), (1, 1.0 - 1e-6), (2, 1.1)] {
            let mut wrong = spring.clone();
            wrong[i] *= factor;
            let e = edited("sim.end_spring", Value::Reals(wrong));
            assert!(e.contains("sim.end_spring"), "{e}");
        }
        let e = edited("sim.end_spring", Value::Reals(vec![f64::NAN, 0.0, 0.0]));
        assert!(e.contains("sim.end_spring"), "{e}");
        let e = edited("sim.end_spring", Value::Reals(vec![1.0]));
        assert!(e.contains("sim.end_spring"), "{e}");
    }

    #[test]
    fn every_decoded_field_is_validated() {
        let mut y = vec![0.0; STATES];
        y[3] = f64::NAN;
        assert!(edited("sim.y", Value::Reals(y)).contains("finite"));
        for t in [1e300, -1e300, f64::NAN] {
            let e = edited("sim.time", Value::Reals(vec![t]));
            assert!(e.contains("sim.time"), "{e}");
        }
        let e = edited("sim.elapsed", Value::Reals(vec![-1.0]));
        assert!(e.contains("sim.time"), "{e}");
        let e = edited("var.m_s", Value::Reals(vec![-1.0]));
        assert!(e.contains("m_s"), "{e}");
        let e = edited("var.k_t", Value::Reals(vec![1e300]));
        assert!(e.contains("k_t"), "{e}");
        let e = edited("var.a_wb", Value::Reals(vec![f64::INFINITY]));
        assert!(e.contains("a_wb"), "{e}");
        let e = edited("var.k_air0", Value::Reals(vec![1.0]));
        assert!(e.contains("calculated parameters"), "{e}");
        let e = edited("sim.window_time", Value::Reals(vec![100.0]));
        assert!(e.contains("window_time"), "{e}");
        let e = edited("mtvv.maximum", Value::Reals(vec![-1.0]));
        assert!(e.contains("mtvv.maximum"), "{e}");
        let e = edited("model.start_time", Value::Reals(vec![f64::INFINITY]));
        assert!(e.contains("start_time"), "{e}");
        let e = edited(
            "model.input_derivatives",
            Value::Reals(vec![0.0, f64::NAN, 0.0, 0.0]),
        );
        assert!(e.contains("input_derivatives"), "{e}");
        // A stroke the bag cannot take.
        let mut y = vec![0.0; STATES];
        y[2] = 1.0;
        let e = edited("sim.y", Value::Reals(y));
        assert!(e.contains("domain"), "{e}");
    }
}

mod properties {
    use super::*;
    use crate::model_description::RoadClass;
    use proptest::prelude::*;

    fn road_class(i: u8) -> RoadClass {
        RoadClass::from_i32(i32::from(i)).unwrap_or(RoadClass::B)
    }

    const SEED: u64 = 2026;

    /// Log-uniform over [10^lo, 10^hi].
    fn decades(lo: f64, hi: f64) -> impl Strategy<Value = f64> {
        (lo..hi).prop_map(|e| 10f64.powf(e))
    }

    proptest! {
        // A fixed seed: a reproducible sample of the box, the same in every run.
        #![proptest_config(ProptestConfig {
            cases: 64,
            rng_seed: proptest::test_runner::RngSeed::Fixed(SEED),
            ..ProptestConfig::default()
        })]

        /// Across the declared parameter box (scale parameters log-uniform over their declared
        /// range, k_t up to its maximum 1e8 N/m; alpha over [0, 2 A_0], so bags with less than 1 cm of
        /// compression travel V_0 / alpha are drawn too, and must be refused): initialization
        /// refuses with a reason, or every step is fmi2OK with
        /// finite outputs and the statistics within 0.1 % of the run at a quarter of the
        /// substep, or a step is a Discard that leaves finite outputs behind.
        #[test]
        fn converged_or_refused_across_the_declared_box(
            m_s in decades(0.0, 6.0), m_u in decades(-1.0, 5.0), c in decades(0.0, 7.0),
            k_t in decades(3.0, 8.0), c_t in decades(0.0, 5.0), p_a in decades(4.0, 6.0),
            p_0 in decades(3.0, 8.0), v_0 in decades(-4.0, 1.0), a_0 in decades(-3.0, 1.0),
            alpha_ratio in 0.0..2.0f64, beta in -0.5..0.5f64, n in 1.0..1.4f64,
            g in decades(-1.0, 2.0), v in 0.0..35.0f64, step in decades(-5.0, -3.0),
            class in 1u8..=8, lift_off in any::<bool>(), levelling in any::<bool>(),
            linear in any::<bool>(), seed in any::<i32>(),
        ) {
            let mut m = Model::new();
            let p = &mut m.variables.parameters;
            (p.m_s, p.m_u, p.c, p.k_t, p.c_t, p.p_a, p.p_0, p.V_0, p.A_0) =
                (m_s, m_u, c, k_t, c_t, p_a, p_0, v_0, a_0);
            (p.alpha, p.beta, p.n, p.g, p.v, p.maxSolverStep) =
                ((alpha_ratio * a_0).min(10.0), beta, n, g, v, step);
            p.roadClass = road_class(class);
            p.tyreLiftOff = lift_off;
            p.levelling = levelling;
            p.airSpring = if linear { AirSpringModel::Linear } else { AirSpringModel::Nonlinear };
            p.roadSeed = seed;
            p.roadHarmonics = 200;
            // Long enough for many periods of the fastest mode, short enough for the stiff
            // cases' small substeps.
            let probe = {
                let mut probe = m.clone();
                probe.setup_experiment(0.0, None);
                probe.initialize().ok().and_then(|_| probe.substep())
            };
            let duration = probe.map_or(1.0, |h| (2e4 * h).clamp(0.1, 1.0));
            match converge(m, duration) {
                Ok((h, errors)) => {
                    for (stat, e) in errors {
                        prop_assert!(e <= 1e-3, "{stat} is {e:.3e} off at h = {h:e}");
                    }
                }
                Err(ModelError::InvalidParameters(message)) => prop_assert!(!message.is_empty()),
                Err(ModelError::Discard { message, .. }) => prop_assert!(!message.is_empty()),
                Err(e) => prop_assert!(false, "{e}"),
            }
        }
    }
}

/// The FMI layers' doStep leaves the outputs to the first read
/// (`do_step_leaving_outputs`): whenever they are read, after any number of steps, with input
/// derivatives over the steps, after an input set since, they are the outputs the eager
/// `do_step_at` stored, bit for bit (`Debug` prints every f64 to the last bit, and -0.0).
#[test]
fn outputs_left_to_the_first_read_are_the_step_s_outputs() {
    for source in [RoadSource::Internal, RoadSource::External] {
        let new = || {
            let mut m = Model::new();
            m.variables.parameters.roadSource = source;
            m.variables.parameters.evaluationStart = 0.05;
            m.setup_experiment(0.0, Some(2.0));
            m.initialize().unwrap();
            m
        };
        let (mut eager, mut lazy) = (new(), new());
        let h = 1e-3;
        for k in 0..400 {
            let t = k as f64 * h;
            if source == RoadSource::External {
                // A road input with derivatives over the step, which the step's end
                // extrapolates and a set afterwards replaces.
                let q = 0.01 * (7.0 * t).sin();
                let dq = 0.07 * (7.0 * t).cos();
                for m in [&mut eager, &mut lazy] {
                    m.variables.inputs.q_in = q;
                    m.variables.inputs.dq_in = dq;
                    m.set_input_derivative(vr::q_in, 1, dq).unwrap();
                    m.set_input_derivative(vr::dq_in, 1, -0.49 * q).unwrap();
                }
                lazy.inputs_set();
                lazy.refresh_outputs().unwrap();
                eager.refresh_outputs().unwrap();
            }
            eager.do_step_at(t, h).unwrap();
            lazy.do_step_leaving_outputs(t, h).unwrap();
            assert!(
                lazy.outputs_pending(),
                "{source:?}: step {k} stored its outputs"
            );
            if k % 7 == 3 {
                lazy.refresh_outputs().unwrap();
                assert!(!lazy.outputs_pending());
                assert_eq!(
                    format!("{:?}", lazy.variables.outputs),
                    format!("{:?}", eager.variables.outputs),
                    "{source:?}: outputs read after step {k}"
                );
            }
        }
    }
}
