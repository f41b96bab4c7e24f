//! Cost of one fmi2DoStep(1 ms) through the C ABI in several configurations, of a minimal
//! hand-written loop of the same linear physics without any FMI layer, and of the road per
//! sample for 100, 1,000 and 10,000 harmonics. `scripts/bench.sh` runs this and prints ratios.
//!
//! Side by side in the same run (issue 15): the model's own step (no FMI layer) with the
//! exponential integrator and with RK4 over the whole ODE, the integrator before it, in every
//! configuration; fmi2DoStep with communication steps of 1, 10 and 100 ms (criterion's
//! throughput is per simulated ms); and a co-simulation master's whole step: the default car
//! with one output read after each step, and the external road fed before each one.

use std::ffi::CString;
use std::hint::black_box;

use criterion::{BenchmarkId, Criterion, Throughput, criterion_group, criterion_main};
use fmi::fmi2::binding::{fmi2CallbackFunctions, fmi2Component};
use quarter_car_air_suspension::fmi2::{
    fmi2DoStep, fmi2EnterInitializationMode, fmi2ExitInitializationMode, fmi2FreeInstance,
    fmi2GetReal, fmi2Instantiate, fmi2SetBoolean, fmi2SetInteger, fmi2SetReal, fmi2SetupExperiment,
};
use quarter_car_air_suspension::model::Model;
use quarter_car_air_suspension::model_description::{AirSpringModel, GUID, RoadSource, vr};
use quarter_car_air_suspension::road::{RoadProfile, RoadSpec, class_gd_n0};

const H: f64 = 1e-3;

struct Instance {
    c: fmi2Component,
    t: f64,
    _callbacks: Box<fmi2CallbackFunctions>,
}

impl Instance {
    /// roadSource: 1 internal, 2 external; airSpring: 1 nonlinear, 2 linear.
    fn new(road_source: i32, air_spring: i32, evaluation: bool) -> Self {
        let callbacks = Box::new(fmi2CallbackFunctions {
            logger: None,
            allocateMemory: None,
            freeMemory: None,
            stepFinished: None,
            componentEnvironment: std::ptr::null_mut(),
        });
        let name = CString::new("bench").unwrap();
        let guid = CString::new(GUID).unwrap();
        unsafe {
            let c = fmi2Instantiate(
                name.as_ptr(),
                1,
                guid.as_ptr(),
                c"".as_ptr(),
                &*callbacks,
                0,
                0,
            );
            assert!(!c.is_null());
            fmi2SetInteger(
                c,
                [vr::roadSource, vr::airSpring].as_ptr(),
                2,
                [road_source, air_spring].as_ptr(),
            );
            fmi2SetBoolean(
                c,
                [vr::evaluation].as_ptr(),
                1,
                [i32::from(evaluation)].as_ptr(),
            );
            // No stop time: a 10 km road, driven round and round.
            fmi2SetupExperiment(c, 0, 0.0, 0.0, 0, 0.0);
            fmi2EnterInitializationMode(c);
            assert_eq!(fmi2ExitInitializationMode(c), 0);
            Instance {
                c,
                t: 0.0,
                _callbacks: callbacks,
            }
        }
    }

    fn step(&mut self) {
        self.step_of(H);
    }

    fn get(&self, vr: u32) -> f64 {
        let mut value = 0.0;
        let status = unsafe { fmi2GetReal(self.c, &vr, 1, &mut value) };
        debug_assert_eq!(status, 0);
        value
    }

    /// The external road at the current communication point, as a master feeds it: q_in and
    /// dq_in of a 7 rad/s wave of 1 cm.
    fn feed_road(&mut self) {
        let (q, dq) = (0.01 * (7.0 * self.t).sin(), 0.07 * (7.0 * self.t).cos());
        let status =
            unsafe { fmi2SetReal(self.c, [vr::q_in, vr::dq_in].as_ptr(), 2, [q, dq].as_ptr()) };
        debug_assert_eq!(status, 0);
    }

    fn step_of(&mut self, h: f64) {
        let status = unsafe { fmi2DoStep(self.c, self.t, h, 1) };
        debug_assert_eq!(status, 0);
        self.t += h;
    }
}

impl Drop for Instance {
    fn drop(&mut self) {
        unsafe { fmi2FreeInstance(self.c) }
    }
}

/// The same linear quarter car (Table 2, eq. 8 stiffness), RK4 at 1 ms, written directly:
/// the floor of what one step of this physics can cost.
struct HandWritten {
    y: [f64; 4],
    q: f64,
}

impl HandWritten {
    const M_S: f64 = 4871.0;
    const M_U: f64 = 1554.0;
    const C: f64 = 25539.0;
    const K_T: f64 = 1.7933e6;
    const C_T: f64 = 2414.0;
    const K: f64 = 1.4 * (2.865e6 + 1e5) * 0.0906 * 0.0906 / 0.0333;

    fn rhs(&self, y: &[f64; 4]) -> [f64; 4] {
        let [z_s, v_s, z_u, v_u] = *y;
        let f = Self::K * (z_u - z_s) + Self::C * (v_u - v_s);
        let f_t = Self::K_T * (self.q - z_u) - Self::C_T * v_u;
        [v_s, f / Self::M_S, v_u, (f_t - f) / Self::M_U]
    }

    fn step(&mut self) {
        let y = self.y;
        let add = |a: &[f64; 4], b: &[f64; 4], s: f64| {
            [
                a[0] + s * b[0],
                a[1] + s * b[1],
                a[2] + s * b[2],
                a[3] + s * b[3],
            ]
        };
        let k1 = self.rhs(&y);
        let k2 = self.rhs(&add(&y, &k1, H / 2.0));
        let k3 = self.rhs(&add(&y, &k2, H / 2.0));
        let k4 = self.rhs(&add(&y, &k3, H));
        for i in 0..4 {
            self.y[i] += H / 6.0 * (k1[i] + 2.0 * k2[i] + 2.0 * k3[i] + k4[i]);
        }
    }
}

/// The hand-written floor in a group, beside what the group measures.
fn bench_hand_written(group: &mut criterion::BenchmarkGroup<'_, criterion::measurement::WallTime>) {
    let mut hand = HandWritten {
        y: [0.0; 4],
        q: 0.01,
    };
    group.bench_function("hand_written_linear", |b| {
        b.iter(|| {
            hand.step();
            black_box(&hand.y);
        })
    });
}

fn do_step(c: &mut Criterion) {
    let mut group = c.benchmark_group("doStep_1ms");
    for (name, road, spring, evaluation) in CONFIGS {
        let mut instance = Instance::new(road, spring, evaluation);
        group.bench_function(name, |b| b.iter(|| instance.step()));
    }
    bench_hand_written(&mut group);
    group.finish();
}

/// The configurations of the benchmarks: (name, roadSource, airSpring, evaluation).
const CONFIGS: [(&str, i32, i32, bool); 5] = [
    ("default", 1, 1, true),
    ("linear_spring", 1, 2, true),
    ("external_road", 2, 1, true),
    ("evaluation_off", 1, 1, false),
    ("all_off", 2, 2, false),
];

/// The model's own doStep(1 ms), without the FMI layer: the exponential integrator beside RK4
/// over the whole ODE (the integrator before it), and the hand-written floor.
fn integrator(c: &mut Criterion) {
    let mut group = c.benchmark_group("model_step_1ms");
    for (name, road, spring, evaluation) in CONFIGS {
        for rk4 in [false, true] {
            let mut m = Model::new();
            let p = &mut m.variables.parameters;
            if road == 2 {
                p.roadSource = RoadSource::External;
            }
            if spring == 2 {
                p.airSpring = AirSpringModel::Linear;
            }
            p.evaluation = evaluation;
            m.setup_experiment(0.0, None);
            m.initialize().unwrap();
            if rk4 {
                m.use_rk4_only();
            }
            let mut k = 0u64;
            let label = format!("{name}/{}", if rk4 { "rk4" } else { "exponential" });
            group.bench_function(label, |b| {
                b.iter(|| {
                    m.do_step_at(k as f64 * H, H).unwrap();
                    k += 1;
                })
            });
        }
    }
    bench_hand_written(&mut group);
    group.finish();
}

/// fmi2DoStep with longer communication steps: the per-step work (checks, outputs) is shared
/// by more substeps.
fn communication_steps(c: &mut Criterion) {
    let mut group = c.benchmark_group("doStep_per_ms");
    for (name, road, spring, evaluation) in [CONFIGS[0], CONFIGS[4]] {
        for ms in [1u64, 10, 100] {
            let mut instance = Instance::new(road, spring, evaluation);
            group.throughput(Throughput::Elements(ms));
            let h = ms as f64 * 1e-3;
            group.bench_function(format!("{name}/{ms}ms"), |b| b.iter(|| instance.step_of(h)));
        }
    }
    group.finish();
}

/// A co-simulation master's step at 1 ms, everything it calls: the default car with `a_s` read
/// after each step (fmpy's and libcosim's loop), and the external road fed before each step with
/// the tyre force read after it.
fn master_step(c: &mut Criterion) {
    let mut group = c.benchmark_group("master_step_1ms");
    let mut default = Instance::new(1, 1, true);
    group.bench_function("default_read", |b| {
        b.iter(|| {
            default.step();
            black_box(default.get(vr::a_s))
        })
    });
    let mut fed = Instance::new(2, 1, true);
    group.bench_function("external_road_fed", |b| {
        b.iter(|| {
            fed.feed_road();
            fed.step();
            black_box(fed.get(vr::F_t))
        })
    });
    group.finish();
}

fn road_sample(c: &mut Criterion) {
    let mut group = c.benchmark_group("road_sample");
    for harmonics in [100usize, 1_000, 10_000] {
        let road = RoadProfile::generate(&RoadSpec {
            gd_n0: class_gd_n0(1),
            n_min: 0.011,
            n_max: 2.83,
            harmonics,
            seed: 1,
            length: 4000.0,
        })
        .unwrap();
        let mut x = 0.0;
        group.bench_with_input(BenchmarkId::from_parameter(harmonics), &road, |b, road| {
            b.iter(|| {
                x += 0.02;
                black_box(road.sample(black_box(x)))
            })
        });
    }
    group.finish();
}

criterion_group!(
    benches,
    do_step,
    integrator,
    communication_steps,
    master_step,
    road_sample
);
criterion_main!(benches);
